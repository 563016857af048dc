# expect: 5:83: primitive 'reach': 'weights' needs n_dims x n_basis = 3 x 3 = 9 values (one row per dimens
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0, 0.4], n_basis: 3, weights: [[1, 2, 3], [4, 5, 6]]}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
