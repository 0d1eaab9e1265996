"""A rerun recording of an in-process flight (``uautopilot fly --rrd``), made as a SITL one is.

The in-process loop has no MAVLink link, so this builds the telemetry the autopilot would
stream (the same ``Telemetry`` piece, on simulation time, from the same kind of snapshot),
packs and decodes each message exactly as a link would, and hands it to the same
``Dashboard`` that replays .tlog files. The recording of a flight therefore has the same entity
paths whichever way it was flown, plus the controller internals (``ControllerLog``), which the
MAVLink stream does not carry. The photos the mission's camera takes go in as the runtime sends
them (CAMERA_TRIGGER, CAMERA_IMAGE_CAPTURED: ``mavlink_bridge.gcs.camera``).
"""

from __future__ import annotations

from mavlink_bridge.dashboard import ControllerLog, Dashboard, DashboardOptions, new_recording
from mavlink_bridge.framing import decode_frame, mavlink
from mavlink_bridge.gcs.camera import photo_messages
from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.gcs.telemetry import Telemetry, VehicleSnapshot
from uautopilot.mission.model import Mission
from uautopilot.vehicles.events import ItemReached, PhotoTaken
from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams
from uautopilot.vehicles.quadrotor.stack import cascade_attitude_target


class FlightRecording:
    """``observe`` once per control step (``sim.flight.fly_mission(observer=...)``)."""

    def __init__(self, path: str, mission: Mission, params: QuadrotorParams = THESIS_QUADROTOR):
        """params: the vehicle (its motor range is what the limit lines show)."""
        self.mission = mission
        self.params = params
        self.rec = new_recording()
        self.rec.save(path)
        options = DashboardOptions(
            mission=mission,
            controller_tab=True,
            u_min_v2=params.u_min_v2,
            u_max_v2=params.u_max_v2,
        )
        self.dashboard = Dashboard(self.rec, options)
        self.controller_log = ControllerLog(self.rec)
        self.telemetry = Telemetry()
        self._mav = mavlink.MAVLink(None, 1, 1)

    def _feed(self, msgs, t: float) -> None:
        for msg in msgs:
            self.dashboard.handle(decode_frame(msg.pack(self._mav)), t)

    def observe(self, t: float, state, u, g, controller, dt: float) -> None:
        """After the controller's step at sim time ``t``: state (12,), command u (4,) V^2,
        the guidance output ``g`` and the controller (its ``last`` when it flew)."""
        seq = g.mission_seq
        flying = g.armed and g.setpoint is not None and isinstance(controller, QuadrotorCascade)
        self.telemetry.update(
            VehicleSnapshot(
                sim_time_s=t,
                state=state,
                home=self.mission.home,
                armed=g.armed,
                mode=FlightMode[g.mode.name],
                landed_state=int(g.landed_state),
                u_v2=u,
                u_max_v2=self.params.u_max_v2,
                mission_current=seq - 1 if seq is not None else 0,  # PX4 wire numbering
                mission_total=len(self.mission.items),
                mission_state=int(g.mission_state),
                setpoint=g.setpoint,
                attitude_target=cascade_attitude_target(controller) if flying else None,
            )
        )
        self._feed(self.telemetry.tick(t, t), t)
        self._feed(
            [
                mavlink.MAVLink_mission_item_reached_message(ev.seq - 1)
                for ev in g.events
                if isinstance(ev, ItemReached)
            ],
            t,
        )
        for ev in g.events:  # where the camera took each photo, as the runtime sends it
            if isinstance(ev, PhotoTaken):
                self._feed(photo_messages(ev, self.mission.home, round(t * 1e6)), t)
        if flying:
            self.controller_log.log(t, controller.last, state, dt)

    def close(self):
        """Flush everything; returns the dashboard's report (what the stream had and lacked)."""
        self.controller_log.flush()
        report = self.dashboard.finish()
        self.rec.flush()
        return report
