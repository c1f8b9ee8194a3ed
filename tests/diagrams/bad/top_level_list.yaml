# expect: a diagram must be a mapping
# line: 3
- blockrun: 1
- name: top_level_list
