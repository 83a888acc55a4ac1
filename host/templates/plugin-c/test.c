/*
 * test_{{name}}: {{name}} driven through its descriptor exactly as the host drives it (create,
 * step, set_mode, set_param, save_state, load_state), against its law written out here.
 *   make test      (or: cc -std=c11 -Wall -Wextra -I {{include}} test_{{name}}.c {{name}}.c -o test_{{name}} -lm)
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "multicon.h"

static int failures = 0;
#define CHECK(cond, ...)                                                 \
    do {                                                                 \
        if (!(cond)) {                                                   \
            failures++;                                                  \
            fprintf(stderr, "%s:%d: %s: ", __FILE__, __LINE__, #cond);   \
            fprintf(stderr, __VA_ARGS__);                                \
            fprintf(stderr, "\n");                                       \
        }                                                                \
    } while (0)

static const McPluginDescriptor *D;
static char message[256];
static McErrorBuf err = {message, sizeof message};

/* The value of every input, output and parameter of one instance, as the host keeps them. */
typedef struct {
    void *instance;
    double sp, y, u, terms[2], model[3];
} Loop;

/* Create with kc, bias and the table's defaults for the rest; returns the status. */
static int32_t create(Loop *loop, double kc, double bias) {
    double params[4];
    size_t n = 0;
    for (size_t i = 0; i < D->n_ports; i++) {
        if (D->ports[i].role == MC_ROLE_PARAMETER) {
            params[n++] = D->ports[i].default_value[0];
        }
    }
    params[0] = kc;
    params[1] = bias;
    McValue values[4];
    for (size_t i = 0; i < 4; i++) {
        values[i] = (McValue){{MC_KIND_SCALAR, 1, 1}, &params[i], 1};
    }
    McHost host = {sizeof host, 0, NULL, NULL, 1.0};
    memset(loop, 0, sizeof *loop);
    return D->create(values, 4, &host, &loop->instance, err);
}

static McStepContext context(Loop *loop, uint32_t mode, McValue in[2], McValueMut out[3]) {
    in[0] = (McValue){{MC_KIND_SCALAR, 1, 1}, &loop->sp, 1};
    in[1] = (McValue){{MC_KIND_SCALAR, 1, 1}, &loop->y, 1};
    out[0] = (McValueMut){{MC_KIND_SCALAR, 1, 1}, &loop->u, 1};
    out[1] = (McValueMut){{MC_KIND_VECTOR, 2, 1}, loop->terms, 2};
    out[2] = (McValueMut){{MC_KIND_TRANSFER_FUNCTION, 1, 1}, loop->model, 3};
    return (McStepContext){sizeof(McStepContext), mode, 0.0, 1.0, 0, in, 2, out, 3, NULL};
}

/* One step in `mode` with setpoint sp and measurement y; returns u. */
static double step(Loop *loop, uint32_t mode, double sp, double y) {
    McValue in[2];
    McValueMut out[3];
    loop->sp = sp;
    loop->y = y;
    McStepContext ctx = context(loop, mode, in, out);
    CHECK(D->step(loop->instance, &ctx, err) == MC_OK, "step: %s", message);
    return loop->u;
}

static void set_mode(Loop *loop, uint32_t mode) {
    McValue in[2];
    McValueMut out[3];
    McStepContext ctx = context(loop, mode, in, out);
    CHECK(D->set_mode(loop->instance, mode, &ctx, err) == MC_OK, "set_mode: %s", message);
}

static int32_t set(Loop *loop, uint32_t port, double v) {
    McValue value = {{MC_KIND_SCALAR, 1, 1}, &v, 1};
    return D->set_param(loop->instance, port, &value, err);
}

static uint32_t port_index(const char *name) {
    for (uint32_t i = 0; i < D->n_ports; i++) {
        if (strcmp(D->ports[i].name, name) == 0) {
            return i;
        }
    }
    fprintf(stderr, "no port '%s'\n", name);
    failures++;
    return 0;
}

int main(void) {
    D = multicon_plugin_descriptor();
    CHECK(D->abi_major == MC_ABI_MAJOR && D->abi_minor <= MC_ABI_MINOR, "ABI %u.%u", D->abi_major, D->abi_minor);
    CHECK(strcmp(D->name, "{{name}}") == 0, "name %s", D->name);
    /* Inputs, then outputs, then parameters: the order the IN_, OUT_, PARAM_ numbers assume. */
    for (size_t i = 1; i < D->n_ports; i++) {
        CHECK(D->ports[i - 1].role <= D->ports[i].role, "port %zu (%s) is out of role order", i, D->ports[i].name);
    }

    Loop a;
    CHECK(create(&a, 2.0, 50.0) == MC_OK, "create: %s", message);
    CHECK(step(&a, MC_MODE_AUTO, 10.0, 7.0) == 50.0 + 2.0 * 3.0, "u = bias + kc e");
    CHECK(a.terms[0] == 6.0 && a.terms[1] == 50.0, "terms %g %g", a.terms[0], a.terms[1]);
    CHECK(a.model[0] == 2.0 && a.model[1] == 1.0 && a.model[2] == 1.0, "model");
    CHECK(step(&a, MC_MODE_AUTO, 10.0, -100.0) == 100.0, "held at u_max");

    /* Out of range: refused with the reason, and nothing changes. */
    Loop b;
    CHECK(create(&b, 250.0, 0.0) == MC_ERR, "kc = 250 accepted");
    CHECK(strcmp(message, "parameter 'kc' must be within [0, 100], got 250") == 0, "message: %s", message);
    CHECK(set(&a, port_index("kc"), -1.0) == MC_ERR && strstr(message, "within [0, 100]"), "kc = -1: %s", message);
    CHECK(set(&a, port_index("u_max"), -5.0) == MC_ERR && strstr(message, "u_min < u_max"), "u_max: %s", message);

    /* Manual to auto starts from the operator's output. */
    Loop c;
    create(&c, 2.0, 50.0);
    step(&c, MC_MODE_AUTO, 10.0, 8.0);
    set_mode(&c, MC_MODE_MANUAL);
    step(&c, MC_MODE_MANUAL, 10.0, 8.0);
    c.u = 30.0; /* the operator moves the valve */
    set_mode(&c, MC_MODE_AUTO);
    CHECK(step(&c, MC_MODE_AUTO, 10.0, 8.0) == 30.0, "bump: u = %g", c.u);
    CHECK(step(&c, MC_MODE_AUTO, 10.0, 9.0) == 28.0, "then the law: u = %g", c.u);

    /* A new gain does not move the output. */
    CHECK(set(&c, port_index("kc"), 5.0) == MC_OK, "kc = 5: %s", message);
    CHECK(step(&c, MC_MODE_AUTO, 10.0, 9.0) == 28.0, "bump after kc: u = %g", c.u);

    /* A saved state continues exactly in a new instance. */
    uint8_t state[64];
    size_t len = 0;
    CHECK(D->save_state(c.instance, state, sizeof state, &len, err) == MC_OK && len == 16, "save_state");
    Loop d;
    create(&d, 5.0, 0.0);
    CHECK(D->load_state(d.instance, state, len, err) == MC_OK, "load_state: %s", message);
    CHECK(D->load_state(d.instance, state, 8, err) == MC_ERR, "a state of 8 bytes accepted");
    CHECK(step(&d, MC_MODE_AUTO, 10.0, 9.5) == step(&c, MC_MODE_AUTO, 10.0, 9.5), "after load: %g vs %g", d.u, c.u);

    D->destroy(a.instance);
    D->destroy(c.instance);
    D->destroy(d.instance);
    if (failures > 0) {
        fprintf(stderr, "test_{{name}}: %d check(s) failed\n", failures);
        return 1;
    }
    printf("test_{{name}}: all checks passed\n");
    return 0;
}
