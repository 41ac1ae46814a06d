"""Production cells (thesis Sec. 1.2, 1.5): wire-harness configuration and planning, the EPLAN
cable warehouse."""
