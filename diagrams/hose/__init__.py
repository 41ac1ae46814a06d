"""Medical hose inspection cell applications on the tactile station (thesis Sec. 1.3)."""
