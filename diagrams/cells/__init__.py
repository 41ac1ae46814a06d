"""Production-cell applications: wire harness assembly, cable warehouse fill / unload."""
