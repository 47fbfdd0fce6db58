"""Controllers (reaction law eqs. 35-37, nominal coordinated controller) and mode logic."""
