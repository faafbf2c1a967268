"""Simulation of the cell: a simulated UR5 behind the UR driver's interfaces."""
