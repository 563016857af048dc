# expect: 1:1: empty skill file: expected a mapping with 'skill', 'robot', 'primitives' and a graph
# nothing here
