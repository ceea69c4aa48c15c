# Four robots crossing corner to opposite corner among 10 random obstacles (Section 5.4, Table 4,
# Fig. 8: the `sparse` scenario, 15 m x 15 m), seed 0.
scenario: sparse
robots: 4
seed: 0
