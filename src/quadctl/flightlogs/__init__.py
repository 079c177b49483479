"""Real flight logs read into typed records (NED/FRD, SI units)."""
