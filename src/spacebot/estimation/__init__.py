"""State estimation: attitude MEKF and velocity KF (paper section VI.B)."""
