# The robust model's second mined training set (docs/reproduction.md, section 8):
# hard_train_mined.yaml, then the 14 hard layouts among the first 400 of seeds 306 and 307
# where the robust model of that time (now models/variants/robust_unguarded/) collided (11)
# or came within 5 mm of an obstacle (3),
# renamed seed306-N, seed307-N:
#   python -m fuzzydsl.sim.layouts h306.yaml --count 400 --seed 306 --hard   (and 307)
# Hard layouts: gaps between obstacles may be closed; each layout has a shortest
# path keeping 10 mm more than the body from every obstacle (docs/simulation.md).
defaults:
  obstacle_radius: 15
scenarios:
  - name: ix-1
    start: [0, 0]
    heading: pi/2
    target: [300, 200]
    obstacles: [[100, 100]]
    tags: [paper, table-ix, one-obstacle]
  - name: ix-2
    start: [0, 0]
    heading: 0
    target: [300, 300]
    obstacles: [[150, 150]]
    tags: [paper, table-ix, one-obstacle]
  - name: ix-3
    start: [0, 0]
    heading: pi/2
    target: [200, 250]
    obstacles: [[100, 150]]
    tags: [paper, table-ix, one-obstacle]
  - name: x-1
    start: [0, 0]
    heading: 0
    target: [300, 300]
    obstacles: [[100, 150], [200, 200]]
    tags: [paper, table-x, two-obstacles]
  - name: x-2
    start: [0, 0]
    heading: pi/4
    target: [300, 300]
    obstacles: [[100, 150], [200, 150]]
    tags: [paper, table-x, two-obstacles]
  - name: x-3
    start: [0, 0]
    heading: pi/4
    target: [250, 300]
    obstacles: [[100, 150], [150, 200]]
    tags: [paper, table-x, two-obstacles]
  - name: x-4
    start: [0, 0]
    heading: pi/4
    target: [300, 300]
    obstacles: [[100, 100], [150, 200]]
    tags: [paper, table-x, two-obstacles]
  - name: random-01
    start: [0, 0]
    heading: -2.6012
    target: [-134.9, -417.8]
    obstacles: [[-54.6, -301.7], [-116.8, -100.4]]
    tags: [random, obstacles-2, heading=-2.6012, hard]
  - name: random-02
    start: [0, 0]
    heading: -0.4382
    target: [330.6, 187.4]
    obstacles: [[231.9, 164]]
    tags: [random, obstacles-1, heading=-0.4382, hard]
  - name: random-03
    start: [0, 0]
    heading: 0.1357
    target: [-156.1, -330.1]
    obstacles: [[-106.9, -90.6], [-130.3, -123.9], [-52.3, -184.7]]
    tags: [random, obstacles-3, heading=0.1357, hard]
  - name: random-04
    start: [0, 0]
    heading: 2.4036
    target: [-14.9, -397.2]
    obstacles: [[33, -219.8], [65.4, -199.1], [-45, -171.1]]
    tags: [random, obstacles-3, heading=2.4036, hard]
  - name: random-05
    start: [0, 0]
    heading: -2.8725
    target: [-214.4, -251.9]
    obstacles: [[-97.6, -218.8], [-195.9, -111.8], [-103.2, -79.5]]
    tags: [random, obstacles-3, heading=-2.8725, hard]
  - name: random-06
    start: [0, 0]
    heading: -2.5682
    target: [28.4, -322.5]
    obstacles: [[73.3, -180.2], [-62.7, -163.9], [56.2, -217.4]]
    tags: [random, obstacles-3, heading=-2.5682, hard]
  - name: random-07
    start: [0, 0]
    heading: 3.094
    target: [259.1, 295.4]
    obstacles: [[116.8, 225.6], [107.5, 80.6]]
    tags: [random, obstacles-2, heading=3.094, hard]
  - name: random-08
    start: [0, 0]
    heading: -2.303
    target: [-89.4, -380.4]
    obstacles: [[-122.7, -233.9], [34.5, -178.8], [-19.1, -175.5]]
    tags: [random, obstacles-3, heading=-2.303, hard]
  - name: random-09
    start: [0, 0]
    heading: 0.739
    target: [11.1, -307.7]
    obstacles: [[-55.4, -123.5], [55.2, -80.8]]
    tags: [random, obstacles-2, heading=0.739, hard]
  - name: random-10
    start: [0, 0]
    heading: -0.5777
    target: [292.7, -173.4]
    obstacles: [[184.7, -112.2], [117.3, -84.3], [172.4, -167]]
    tags: [random, obstacles-3, heading=-0.5777, hard]
  - name: random-11
    start: [0, 0]
    heading: -1.6662
    target: [-289, 271.7]
    obstacles: [[-139.3, 170.6]]
    tags: [random, obstacles-1, heading=-1.6662, hard]
  - name: random-12
    start: [0, 0]
    heading: -1.679
    target: [-47.4, -306.5]
    obstacles: [[-109, -161.7], [57.2, -177.2]]
    tags: [random, obstacles-2, heading=-1.679, hard]
  - name: random-13
    start: [0, 0]
    heading: 0.0008
    target: [263.6, -242.2]
    obstacles: [[177.1, -142.4], [155.2, -64]]
    tags: [random, obstacles-2, heading=0.0008, hard]
  - name: random-14
    start: [0, 0]
    heading: 2.7099
    target: [-255.7, 268.9]
    obstacles: [[-202.5, 111.8]]
    tags: [random, obstacles-1, heading=2.7099, hard]
  - name: random-15
    start: [0, 0]
    heading: -1.3671
    target: [-268.4, -222.5]
    obstacles: [[-134.8, -66.6], [-127.9, -134.8]]
    tags: [random, obstacles-2, heading=-1.3671, hard]
  - name: random-16
    start: [0, 0]
    heading: -2.1653
    target: [328.6, -20.2]
    obstacles: [[201.4, -34.4], [100.4, -55.9]]
    tags: [random, obstacles-2, heading=-2.1653, hard]
  - name: random-17
    start: [0, 0]
    heading: 0.3618
    target: [63.6, 300.9]
    obstacles: [[91.1, 111], [-28, 105.2]]
    tags: [random, obstacles-2, heading=0.3618, hard]
  - name: random-18
    start: [0, 0]
    heading: -2.1251
    target: [-30.6, -325.3]
    obstacles: [[-2.8, -185.2], [-56.9, -181.4], [55.9, -248.7]]
    tags: [random, obstacles-3, heading=-2.1251, hard]
  - name: random-19
    start: [0, 0]
    heading: -2.057
    target: [306.4, -188.2]
    obstacles: [[143.7, 5.2], [203, -58.8]]
    tags: [random, obstacles-2, heading=-2.057, hard]
  - name: random-20
    start: [0, 0]
    heading: 0.3815
    target: [133.2, 428.5]
    obstacles: [[49.5, 272.7], [-32.6, 134]]
    tags: [random, obstacles-2, heading=0.3815, hard]
  - name: random-21
    start: [0, 0]
    heading: 0.0041
    target: [369.6, 51.5]
    obstacles: [[106.7, 13.9]]
    tags: [random, obstacles-1, heading=0.0041, hard]
  - name: random-22
    start: [0, 0]
    heading: -2.0007
    target: [284.8, -205.1]
    obstacles: [[100.4, -157.6], [52.5, -81.2]]
    tags: [random, obstacles-2, heading=-2.0007, hard]
  - name: random-23
    start: [0, 0]
    heading: 0.9257
    target: [-357.1, 149.4]
    obstacles: [[-204.2, 147.9], [-183.7, 99.1]]
    tags: [random, obstacles-2, heading=0.9257, hard]
  - name: random-24
    start: [0, 0]
    heading: 0.9305
    target: [-325.9, 224.4]
    obstacles: [[-207.1, 117.8]]
    tags: [random, obstacles-1, heading=0.9305, hard]
  - name: random-25
    start: [0, 0]
    heading: -1.5013
    target: [-14.6, -435.5]
    obstacles: [[-62.1, -201.6]]
    tags: [random, obstacles-1, heading=-1.5013, hard]
  - name: random-26
    start: [0, 0]
    heading: -1.827
    target: [162.6, -308.5]
    obstacles: [[97.8, -96.9]]
    tags: [random, obstacles-1, heading=-1.827, hard]
  - name: random-27
    start: [0, 0]
    heading: -2.1414
    target: [71, -315.2]
    obstacles: [[41.6, -86.8], [46.9, -192.5], [-16.8, -91]]
    tags: [random, obstacles-3, heading=-2.1414, hard]
  - name: random-28
    start: [0, 0]
    heading: 0.2613
    target: [72.3, -402.8]
    obstacles: [[26.3, -214.8]]
    tags: [random, obstacles-1, heading=0.2613, hard]
  - name: random-29
    start: [0, 0]
    heading: -2.8556
    target: [-51.6, -314.9]
    obstacles: [[67.3, -101.5], [-57.7, -185.2]]
    tags: [random, obstacles-2, heading=-2.8556, hard]
  - name: random-30
    start: [0, 0]
    heading: 2.4321
    target: [-105.6, -283.6]
    obstacles: [[-1.3, -206.6], [-105.4, -65.3], [-70.8, -189.2]]
    tags: [random, obstacles-3, heading=2.4321, hard]
  - name: random-31
    start: [0, 0]
    heading: 1.0344
    target: [-252.5, 292.9]
    obstacles: [[-123.5, 69.4], [-245.8, 152]]
    tags: [random, obstacles-2, heading=1.0344, hard]
  - name: random-32
    start: [0, 0]
    heading: -2.6979
    target: [-231.4, 328]
    obstacles: [[-140.5, 103.8], [-82.8, 186.8], [-54.6, 141.6]]
    tags: [random, obstacles-3, heading=-2.6979, hard]
  - name: random-33
    start: [0, 0]
    heading: -0.3583
    target: [319.7, 266.1]
    obstacles: [[85.9, 151.3], [87.7, 102.6]]
    tags: [random, obstacles-2, heading=-0.3583, hard]
  - name: random-34
    start: [0, 0]
    heading: 0.3276
    target: [-345.9, 205.5]
    obstacles: [[-131.9, 48.5], [-271.5, 78.8]]
    tags: [random, obstacles-2, heading=0.3276, hard]
  - name: random-35
    start: [0, 0]
    heading: 2.1068
    target: [-240.1, -352.6]
    obstacles: [[-170.8, -204.7]]
    tags: [random, obstacles-1, heading=2.1068, hard]
  - name: random-36
    start: [0, 0]
    heading: -0.2852
    target: [-66.5, -293.5]
    obstacles: [[-40.5, -193.1], [-91.5, -97.2]]
    tags: [random, obstacles-2, heading=-0.2852, hard]
  - name: random-37
    start: [0, 0]
    heading: 1.9954
    target: [7.3, 356.1]
    obstacles: [[-61.8, 161.2], [50.7, 230.2]]
    tags: [random, obstacles-2, heading=1.9954, hard]
  - name: random-38
    start: [0, 0]
    heading: -0.3292
    target: [332.2, -241.6]
    obstacles: [[247.3, -110.8], [101.4, -171.6], [116.9, -64]]
    tags: [random, obstacles-3, heading=-0.3292, hard]
  - name: random-39
    start: [0, 0]
    heading: 1.4342
    target: [78.1, 313.5]
    obstacles: [[100.9, 104], [-32.7, 99.3]]
    tags: [random, obstacles-2, heading=1.4342, hard]
  - name: random-40
    start: [0, 0]
    heading: 1.83
    target: [253.3, 295.1]
    obstacles: [[41, 115.7]]
    tags: [random, obstacles-1, heading=1.83, hard]
  - name: seed301-51
    start: [0, 0]
    heading: 1.4321
    target: [-2.6, 395.7]
    obstacles: [[-63.7, 108.5], [14.4, 143.2], [-32.9, 198.8]]
    tags: [random, obstacles-3, heading=1.4321, hard]
  - name: seed301-58
    start: [0, 0]
    heading: -1.1555
    target: [102.7, -295.8]
    obstacles: [[89.1, -52.7], [51.4, -81.5]]
    tags: [random, obstacles-2, heading=-1.1555, hard]
  - name: seed301-76
    start: [0, 0]
    heading: 1.1747
    target: [333.7, 190.7]
    obstacles: [[63.5, 129], [246.7, 73.8]]
    tags: [random, obstacles-2, heading=1.1747, hard]
  - name: seed301-80
    start: [0, 0]
    heading: -2.8935
    target: [-342.7, 73.1]
    obstacles: [[-270.1, -19.7], [-211.4, 115.7], [-174.7, -41.4]]
    tags: [random, obstacles-3, heading=-2.8935, hard]
  - name: seed301-81
    start: [0, 0]
    heading: 0.976
    target: [98.6, 311.2]
    obstacles: [[106.4, 113.2], [60.1, 132.4], [134.9, 164.4]]
    tags: [random, obstacles-3, heading=0.976, hard]
  - name: seed301-97
    start: [0, 0]
    heading: -1.5443
    target: [77.1, -383.9]
    obstacles: [[-11.5, -238.7], [107.5, -191.9], [87.5, -269.5]]
    tags: [random, obstacles-3, heading=-1.5443, hard]
  - name: seed301-141
    start: [0, 0]
    heading: 0.5834
    target: [279.1, 143.4]
    obstacles: [[61.8, 123.4], [193.7, 41.3]]
    tags: [random, obstacles-2, heading=0.5834, hard]
  - name: seed301-149
    start: [0, 0]
    heading: 0.8143
    target: [149.1, 373.5]
    obstacles: [[63.1, 293.4], [26.8, 126.5], [94.5, 79.6]]
    tags: [random, obstacles-3, heading=0.8143, hard]
  - name: seed301-167
    start: [0, 0]
    heading: -0.5454
    target: [334.1, -107.3]
    obstacles: [[138.9, 11.4], [112.8, -70.9]]
    tags: [random, obstacles-2, heading=-0.5454, hard]
  - name: seed301-185
    start: [0, 0]
    heading: -1.8611
    target: [-234.8, -218.8]
    obstacles: [[-125, -113.9], [-24.1, -129.3]]
    tags: [random, obstacles-2, heading=-1.8611, hard]
  - name: seed301-205
    start: [0, 0]
    heading: 0.7202
    target: [305, 113.9]
    obstacles: [[182.8, 14.6], [173.8, 72.7], [150.2, 108.7]]
    tags: [random, obstacles-3, heading=0.7202, hard]
  - name: seed301-226
    start: [0, 0]
    heading: 0.3799
    target: [241.1, 293.6]
    obstacles: [[78.7, 97.1], [116.4, 40], [114.4, 166.7]]
    tags: [random, obstacles-3, heading=0.3799, hard]
  - name: seed301-264
    start: [0, 0]
    heading: 3.0787
    target: [-324.2, -109.9]
    obstacles: [[-96, -35.9], [-116.5, 0.4], [-109.1, -113]]
    tags: [random, obstacles-3, heading=3.0787, hard]
  - name: seed301-279
    start: [0, 0]
    heading: 2.1216
    target: [-75.6, 411.9]
    obstacles: [[-51.3, 267], [-108.1, 231.6], [21.9, 239.5]]
    tags: [random, obstacles-3, heading=2.1216, hard]
  - name: seed301-292
    start: [0, 0]
    heading: -0.0905
    target: [365.5, -169.1]
    obstacles: [[134.1, -2.9], [153.7, -36.2]]
    tags: [random, obstacles-2, heading=-0.0905, hard]
  - name: seed306-125
    start: [0, 0]
    heading: -2.2607
    target: [-218.7, -244.4]
    obstacles: [[-149.6, -87.2], [-93, -124.5]]
    tags: [random, obstacles-2, heading=-2.2607, hard]
  - name: seed306-271
    start: [0, 0]
    heading: -2.8963
    target: [-379, -146.1]
    obstacles: [[-244.9, -26.4], [-180.4, -124.6]]
    tags: [random, obstacles-2, heading=-2.8963, hard]
  - name: seed306-299
    start: [0, 0]
    heading: 1.6603
    target: [-216.2, 296.8]
    obstacles: [[-86.9, 53.2], [-189.1, 184.6], [-11.6, 105.4]]
    tags: [random, obstacles-3, heading=1.6603, hard]
  - name: seed306-355
    start: [0, 0]
    heading: -1.5634
    target: [-63.1, -380.1]
    obstacles: [[2.2, -253.6], [-81.3, -264.8], [-110.9, -241.1]]
    tags: [random, obstacles-3, heading=-1.5634, hard]
  - name: seed306-393
    start: [0, 0]
    heading: 2.4167
    target: [-329.4, 27.7]
    obstacles: [[-219.7, 84.4], [-213.2, 32.6], [-211.5, -61.9]]
    tags: [random, obstacles-3, heading=2.4167, hard]
  - name: seed307-43
    start: [0, 0]
    heading: 2.2369
    target: [-134.1, 278.1]
    obstacles: [[-14.8, 222.1], [-108.2, 165.3]]
    tags: [random, obstacles-2, heading=2.2369, hard]
  - name: seed307-111
    start: [0, 0]
    heading: 2.4185
    target: [-153.9, 260.3]
    obstacles: [[-116.5, 120.1], [-64.5, 198.4]]
    tags: [random, obstacles-2, heading=2.4185, hard]
  - name: seed307-151
    start: [0, 0]
    heading: -1.3513
    target: [27, -312.3]
    obstacles: [[92.9, -88.5], [-29.5, -208.9], [94.8, -199.7]]
    tags: [random, obstacles-3, heading=-1.3513, hard]
  - name: seed307-156
    start: [0, 0]
    heading: 0.3711
    target: [283.7, 146.8]
    obstacles: [[85.5, 103.4], [167, 24.9]]
    tags: [random, obstacles-2, heading=0.3711, hard]
  - name: seed307-164
    start: [0, 0]
    heading: 0.9239
    target: [150.2, 359.5]
    obstacles: [[108.8, 90.2], [12.4, 116.5]]
    tags: [random, obstacles-2, heading=0.9239, hard]
  - name: seed307-229
    start: [0, 0]
    heading: -1.5166
    target: [-33.8, -302.7]
    obstacles: [[-93.5, -182.1], [43.6, -168.2], [51.6, -98]]
    tags: [random, obstacles-3, heading=-1.5166, hard]
  - name: seed307-232
    start: [0, 0]
    heading: -2.6998
    target: [-297.1, -175.9]
    obstacles: [[-192.8, -32], [-140, -181.3], [-101.2, -114.7]]
    tags: [random, obstacles-3, heading=-2.6998, hard]
  - name: seed307-269
    start: [0, 0]
    heading: 0.2825
    target: [310.7, 202.5]
    obstacles: [[90.3, 120.5], [192.6, 36.7]]
    tags: [random, obstacles-2, heading=0.2825, hard]
  - name: seed307-386
    start: [0, 0]
    heading: 1.2713
    target: [-30.8, 328.7]
    obstacles: [[64.9, 158.1], [-15.9, 157]]
    tags: [random, obstacles-2, heading=1.2713, hard]
