# expect: the file is empty
# line: 1
# (nothing but comments)
