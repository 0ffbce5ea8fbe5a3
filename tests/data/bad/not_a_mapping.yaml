# expect: 2: a scenario file must be a mapping
- just
- a list
