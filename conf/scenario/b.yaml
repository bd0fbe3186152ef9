# Scenario B (paper Sec. 4.2.2): four hunters (2.6 m/s) against one evader (2.5 m/s).
name: B
