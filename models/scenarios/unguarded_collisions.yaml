# The two unseen hard layouts where the unguarded robust model
# (models/variants/robust_unguarded/) collided: random-81 of hard_test.yaml (seed 303) and
# random-133 of hard_test_305.yaml (seed 305), renamed. docs/reproduction.md, section 8,
# draws both models on them.
defaults:
  obstacle_radius: 15
scenarios:
  - name: seed303-81
    start: [0, 0]
    heading: 0.3539
    target: [218.9, 214]
    obstacles: [[144.4, 19.4], [58.7, 163.9], [107.7, 78.7]]
    tags: [random, obstacles-3, heading=0.3539, hard]
  - name: seed305-133
    start: [0, 0]
    heading: -0.1197
    target: [299.2, 80.7]
    obstacles: [[184.2, -34.7], [156.7, 49.3], [120, 117.8]]
    tags: [random, obstacles-3, heading=-0.1197, hard]
