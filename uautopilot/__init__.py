"""uautopilot control core: U-model and U-state-space control (pure: no I/O).

Every module here takes state, setpoint and dt in and returns a command; nothing in this
package opens a socket, a file or reads a clock. I/O lives in ``sim``, ``mavlink_bridge`` and
the command line (``uautopilot.cli.main``, which imports those lazily).
"""

__version__ = "0.1.0"
