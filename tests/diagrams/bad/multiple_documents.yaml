# expect: invalid YAML
# line: 7
blockrun: 1
name: multiple_documents
blocks:
  c: {type: Constant, value: 1.0}
---
blockrun: 1
