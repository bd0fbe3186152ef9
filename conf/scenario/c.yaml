# Scenario C (paper Sec. 4.2.3): six hunters (2.6 m/s) against one evader (2.5 m/s).
name: C
