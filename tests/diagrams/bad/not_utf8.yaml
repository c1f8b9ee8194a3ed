# expect: file is not valid UTF-8
blockrun: 1
name: not_utf8
description: café
blocks:
  c: {type: Constant}
