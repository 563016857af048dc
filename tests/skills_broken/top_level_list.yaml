# expect: 2:1: skill file: expected a mapping, got a list
- skill: b
- robot: panda
