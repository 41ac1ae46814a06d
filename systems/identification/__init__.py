"""Real2Sim (thesis Sec. 3.2): joint friction, dynamic parameter identification, digital twin."""
