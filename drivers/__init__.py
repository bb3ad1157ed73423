"""Driver interface and drivers (HEBI actuators, RealSense cameras), installed as
`daisy_runtime.drivers`. Vendor SDKs are imported only in here and in `daisy_runtime.sim`."""
