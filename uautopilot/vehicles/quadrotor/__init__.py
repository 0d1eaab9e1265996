"""Quadrotor of thesis chapter 5: parameters (``params``) and the equations of motion
(``dynamics``), shared by the simulator (``sim.quadrotor``) and the U-state-space controller.

Frames: NED world, FRD body. State x = [x y z vx vy vz phi theta psi p q r] (12), input
u = [u1 u2 u3 u4] squared motor voltages in V^2 (thesis eq. 5.17 with the corrections listed
in docs/thesis.md §5.2).
"""
