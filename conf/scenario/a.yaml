# Scenario A (paper Sec. 4.2.1): one hunter (2.7 m/s) against one evader (2.5 m/s).
name: A
