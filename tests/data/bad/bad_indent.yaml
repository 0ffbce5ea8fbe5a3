# expect: 4: malformed YAML
lake:
  outline: [[0, 0], [400, 0], [400, 300], [0, 300]]
   season: summer
tags: []
