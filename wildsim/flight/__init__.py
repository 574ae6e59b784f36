"""The drones' two fidelities behind one protocol (``base.Flight``): the paper's holonomic drone (``kinematics``)
and MuJoCo quadrotors (``dynamics``) with their airframe (``quadrotor``), controller (``control``) and wind
(``wind``).
"""
