"""daisy-runtime: the joint-space CPG controller of Sun and Sartoretti for the HEBI Daisy hexapod.

Pure algorithms (kinematics, cpg, gaits), the validated configuration (config) and the
entry points (cli). Drivers are installed as `daisy_runtime.drivers`, the simulator as
`daisy_runtime.sim`.
"""

__version__ = "0.1.0"
