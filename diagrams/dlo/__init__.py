"""Cable (DLO) applications: Table 3.1 stability study, cable deposition environment."""
