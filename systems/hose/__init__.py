"""Medical hose inspection cell devices and methods (thesis Sec. 1.3): spiral search,
Go/No-Go, cutter, microscope."""
