# expect: invalid YAML
# expect: character
# line: 8
# Found by tests/engine/test_fuzz.py: a control character (here U+0016) anywhere in the file
# made yaml.reader.ReaderError escape from parse_yaml (the loader is built outside its try).
blockrun: 1
name: control_character
description: "ab"
blocks:
  c: {type: Constant, value: 1.0}
