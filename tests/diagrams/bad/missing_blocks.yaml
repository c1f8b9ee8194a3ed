# expect: missing 'blocks' section
# line: 3
blockrun: 1
name: missing_blocks
