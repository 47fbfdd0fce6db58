"""Sensor models (paper section VI.B, Table 3)."""
