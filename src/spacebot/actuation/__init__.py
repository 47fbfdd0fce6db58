"""Allocation: base force to thruster on-times, base torque to VSCMG commands."""
