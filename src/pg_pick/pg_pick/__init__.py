"""The pick on the arm: timing, lift, the UR driver's interfaces and the driver node."""
