# {{name}}: build the plugin library, and its test (`make test`).
# MULTICON_INCLUDE: the directory of multicon.h (the SDK's include/).
MULTICON_INCLUDE ?= {{include}}
CC ?= cc
CFLAGS ?= -std=c11 -Wall -Wextra -O2

lib{{lib}}.so: {{name}}.c
	$(CC) -shared -fPIC $(CFLAGS) -I $(MULTICON_INCLUDE) {{name}}.c -o $@ -lm

test_{{name}}: test_{{name}}.c {{name}}.c
	$(CC) $(CFLAGS) -I $(MULTICON_INCLUDE) test_{{name}}.c {{name}}.c -o $@ -lm

.PHONY: test clean
test: test_{{name}}
	./test_{{name}}

clean:
	rm -f lib{{lib}}.so test_{{name}}
