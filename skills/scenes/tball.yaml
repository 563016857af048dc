# The T-ball world (Fig. 3.9): a ball on a tee, a bat fixed to the Panda's hand, the ground.
# In the swing posture q = [q1, 0.4, 0, -1.4, 0, 3.37, 0.785] the bat lies horizontal along
# the arm (hand at 0.70 m from the base axis, 0.67 m high); at q1 = 0 its sweet spot passes
# through the ball at 1.0 m from the base axis.
objects:
  ground: {shape: plane, friction: 0.8, restitution: 0.5, color: [0.35, 0.55, 0.3]}
  tee:
    shape: cylinder
    radius: 0.02
    length: 0.63
    position: [1.0, 0.0, 0.315]        # [m] centre: the top face is at 0.63 m
    fixed: true
    friction: 0.8
    color: [0.9, 0.5, 0.1]
  ball:
    shape: sphere
    radius: 0.035
    mass: 0.145                        # [kg] a baseball's mass
    position: [1.0, 0.0, 0.6651]       # resting on the tee's top face
    friction: 0.6
    restitution: 0.6
    color: [0.95, 0.95, 0.95]
  bat:
    shape: cylinder
    radius: 0.025
    length: 0.5
    mass: 0.3
    attach: panda_hand                 # a tool: welded to the hand, along its z axis
    position: [0.0, 0.0, 0.30]
    friction: 0.6
    restitution: 0.6
    color: [0.55, 0.35, 0.2]
