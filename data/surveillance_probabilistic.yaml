# The surveillance case study of Ulusoy et al. (ICRA 2013), Fig. 1, with
# probabilities on the properties the regions show: the paper's first item of
# future work.  The map, the robot and the mission are those of
# data/surveillance.yaml.
#
# ILLUSTRATIVE: the probabilities below are made up for the example; the paper
# gives none.  At every visit a region written as a mapping shows one of its
# properties, drawn afresh from the mapping's distribution.  Here the reward
# of r1 is usually the single big one (rwd1), r2 is more often a threat than
# not, and r4 is rarely dangerous.
name: surveillance-probabilistic
units: m
boundary: [[0, 0], [5, 0], [5, 4], [0, 4]]
robot: {radius: 0.20, safety_margin: 0.05}
initial_region: r5
mission: "base & X(((!base U rwd1) | ((!base U rwd2) & (!base U rwd3))) & ((!dmg1 U base) | (!dmg2 U base)))"
regions:
  - {id: r1, polygon: [[0.35, 1.85], [0.85, 1.85], [0.85, 2.35], [0.35, 2.35]], properties: {rwd1: 0.7, rwd2: 0.3}}
  - {id: r2, polygon: [[2.25, 1.70], [2.75, 1.70], [2.75, 2.20], [2.25, 2.20]], properties: {rwd2: 0.25, rwd3: 0.25, dmg1: 0.5}}
  - {id: r3, polygon: [[4.25, 1.22], [4.75, 1.22], [4.75, 1.72], [4.25, 1.72]], properties: {rwd3: 1}}
  - {id: r4, polygon: [[3.95, 3.05], [4.45, 3.05], [4.45, 3.55], [3.95, 3.55]], properties: {rwd2: 0.8, dmg2: 0.2}}
  - {id: r5, circle: {center: [0.60, 0.60], radius: 0.28}, properties: [base]}
obstacles:
  - {id: o1, polygon: [[2.20, 2.35], [2.80, 2.35], [2.80, 4.00], [2.20, 4.00]], height: 0.5}
  - {id: o2, polygon: [[2.20, 0.80], [2.80, 0.80], [2.80, 1.55], [2.20, 1.55]], height: 0.5}
colors: {rwd1: green, rwd2: cyan, rwd3: blue, dmg1: red, dmg2: yellow, base: gray}
