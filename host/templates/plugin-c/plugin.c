/*
 * {{name}}: a proportional controller with a bias (manual reset), written in C against
 * multicon.h: the starting point that `multicon new plugin {{name}} --lang c` writes.
 *
 *   e(t) = sp(t) - y(t)
 *   u(t) = clamp(bias + kc e(t), u_min, u_max)
 *
 * Manual: the operator owns u; the bias follows it (bias = u - kc e), so the return to auto is
 * bumpless. An on-line change of kc moves the bias by (kc_old - kc_new) e: u does not jump.
 * State (save/load): the bias and the last error.
 *
 * Build (what `make` does):
 *   cc -shared -fPIC -std=c11 -Wall -Wextra -I {{include}} {{name}}.c -o lib{{lib}}.so -lm
 * Test (what `make test` does):
 *   cc -std=c11 -Wall -Wextra -I {{include}} test_{{name}}.c {{name}}.c -o test_{{name}} -lm && ./test_{{name}}
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "multicon.h"

/*
 * Port-table indices. The host passes inputs, outputs and parameters each counted within their
 * role, in table order: keep the table grouped by role (inputs, outputs, parameters) and the
 * IN_, OUT_ and PARAM_ numbers follow from these. test_{{name}}.c checks the grouping.
 */
enum {
    PORT_SP,
    PORT_Y,
    PORT_U,
    PORT_TERMS,
    PORT_MODEL,
    PORT_KC,
    PORT_BIAS,
    PORT_U_MIN,
    PORT_U_MAX,
    N_PORTS
};
enum { IN_SP = PORT_SP, IN_Y = PORT_Y, N_INPUTS };
enum { OUT_U = PORT_U - PORT_U, OUT_TERMS = PORT_TERMS - PORT_U, OUT_MODEL = PORT_MODEL - PORT_U, N_OUTPUTS };
enum { PARAM_KC, PARAM_BIAS, PARAM_U_MIN, PARAM_U_MAX, N_PARAMS };

/* Each parameter's default and range [min, max], in parameter order. */
static const double DEFAULTS[N_PARAMS] = {1.0, 0.0, 0.0, 100.0};
static const double MIN[N_PARAMS] = {0.0, -1e6, -1e6, -1e6};
static const double MAX[N_PARAMS] = {100.0, 1e6, 1e6, 1e6};

#define SCALAR {MC_KIND_SCALAR, 1, 1}
/* Designated initializers: each entry sits at its index whatever the order written. */
static const McPortDesc PORTS[N_PORTS] = {
    [PORT_SP] = {"sp", MC_ROLE_INPUT, 0, SCALAR, 0, "", "setpoint, in the units of y", NULL, 0},
    [PORT_Y] = {"y", MC_ROLE_INPUT, 0, SCALAR, 0, "", "measurement", NULL, 0},
    [PORT_U] = {"u", MC_ROLE_OUTPUT, 0, SCALAR, 0, "", "manipulated variable, within [u_min, u_max]; not written in manual",
                NULL, 0},
    [PORT_TERMS] = {"terms", MC_ROLE_OUTPUT, 0, {MC_KIND_VECTOR, 2, 1}, 0, "", "the two parts of u: [kc e, bias]", NULL, 0},
    [PORT_MODEL] = {"model", MC_ROLE_OUTPUT, 0, {MC_KIND_TRANSFER_FUNCTION, 1, 1}, 0, "", "C(z^-1) = kc, from e to u",
                    NULL, 0},
    [PORT_KC] = {"kc", MC_ROLE_PARAMETER, 0, SCALAR, 0, "", "proportional gain (u per unit of e), 0-100",
                 &DEFAULTS[PARAM_KC], 1},
    [PORT_BIAS] = {"bias", MC_ROLE_PARAMETER, 0, SCALAR, 0, "", "u at zero error; follows u in manual",
                   &DEFAULTS[PARAM_BIAS], 1},
    [PORT_U_MIN] = {"u_min", MC_ROLE_PARAMETER, 0, SCALAR, 0, "", "low output limit", &DEFAULTS[PARAM_U_MIN], 1},
    [PORT_U_MAX] = {"u_max", MC_ROLE_PARAMETER, 0, SCALAR, 0, "", "high output limit", &DEFAULTS[PARAM_U_MAX], 1},
};

typedef struct {
    double k[N_PARAMS]; /* kc, bias, u_min, u_max */
    double last_error;  /* NaN before the first step */
} Controller;

static void set_error(McErrorBuf err, const char *message) {
    if (err.ptr != NULL && err.cap > 0) {
        snprintf(err.ptr, err.cap, "%s", message);
    }
}

static void host_log(const McHost *host, uint32_t level, const char *message) {
    if (host != NULL && host->log != NULL) {
        host->log(host->user, level, message, strlen(message));
    }
}

/* Parameter i must lie in its range (NaN lies in none). */
static int check_range(int i, double v, McErrorBuf err) {
    if (v >= MIN[i] && v <= MAX[i]) {
        return MC_OK;
    }
    char message[160];
    snprintf(message, sizeof message, "parameter '%s' must be within [%g, %g], got %g", PORTS[PORT_KC + i].name,
             MIN[i], MAX[i], v);
    set_error(err, message);
    return MC_ERR;
}

/* Every parameter in range, and the limits leave room for the output. */
static int check(const double k[N_PARAMS], McErrorBuf err) {
    for (int i = 0; i < N_PARAMS; i++) {
        if (check_range(i, k[i], err) != MC_OK) {
            return MC_ERR;
        }
    }
    if (!(k[PARAM_U_MIN] < k[PARAM_U_MAX])) {
        char message[160];
        snprintf(message, sizeof message, "limits must satisfy u_min < u_max, got u_min = %g, u_max = %g",
                 k[PARAM_U_MIN], k[PARAM_U_MAX]);
        set_error(err, message);
        return MC_ERR;
    }
    return MC_OK;
}

static int32_t create(const McValue *params, size_t n_params, const McHost *host, void **out, McErrorBuf err) {
    if (n_params != N_PARAMS) {
        set_error(err, "expected 4 parameters");
        return MC_ERR;
    }
    double k[N_PARAMS];
    for (size_t i = 0; i < N_PARAMS; i++) {
        if (params[i].len != 1) {
            set_error(err, "every parameter is a scalar");
            return MC_ERR;
        }
        k[i] = params[i].data[0];
    }
    if (check(k, err) != MC_OK) {
        return MC_ERR;
    }
    Controller *self = malloc(sizeof *self);
    if (self == NULL) {
        set_error(err, "out of memory");
        return MC_ERR;
    }
    memcpy(self->k, k, sizeof k);
    self->last_error = NAN;
    if (k[PARAM_KC] == 0.0) {
        host_log(host, MC_LOG_WARN, "kc = 0: u stays at the bias");
    }
    *out = self;
    return MC_OK;
}

static int32_t step(void *instance, const McStepContext *ctx, McErrorBuf err) {
    Controller *self = instance;
    double sp = ctx->inputs[IN_SP].data[0], y = ctx->inputs[IN_Y].data[0];
    if (!isfinite(sp) || !isfinite(y)) {
        /* An error holds the outputs and puts the loop in manual: the safe side. */
        set_error(err, "setpoint or measurement is not finite");
        return MC_ERR;
    }
    double e = sp - y, kc = self->k[PARAM_KC];
    double *u = ctx->outputs[OUT_U].data;
    if (ctx->mode == MC_MODE_AUTO) {
        u[0] = fmin(fmax(self->k[PARAM_BIAS] + kc * e, self->k[PARAM_U_MIN]), self->k[PARAM_U_MAX]);
    } else {
        /* The operator owns u (the host pre-fills it): follow it. */
        self->k[PARAM_BIAS] = u[0] - kc * e;
    }
    self->last_error = e;
    double *terms = ctx->outputs[OUT_TERMS].data;
    terms[0] = kc * e;
    terms[1] = self->k[PARAM_BIAS];
    double *model = ctx->outputs[OUT_MODEL].data;
    model[0] = kc;
    model[1] = 1.0;
    model[2] = ctx->period;
    return MC_OK;
}

/* Into auto: align the bias with the output as it is now, so that auto starts there. */
static int32_t set_mode(void *instance, uint32_t mode, const McStepContext *ctx, McErrorBuf err) {
    (void)err;
    Controller *self = instance;
    double e = ctx->inputs[IN_SP].data[0] - ctx->inputs[IN_Y].data[0];
    if (mode == MC_MODE_AUTO && isfinite(e)) {
        self->k[PARAM_BIAS] = ctx->outputs[OUT_U].data[0] - self->k[PARAM_KC] * e;
        self->last_error = e;
    }
    return MC_OK;
}

static int32_t set_param(void *instance, uint32_t port, const McValue *value, McErrorBuf err) {
    Controller *self = instance;
    if (port < PORT_KC || port >= N_PORTS || value->len != 1) {
        set_error(err, "not a scalar parameter of {{name}}");
        return MC_ERR;
    }
    double k[N_PARAMS];
    memcpy(k, self->k, sizeof k);
    k[port - PORT_KC] = value->data[0];
    if (check(k, err) != MC_OK) {
        return MC_ERR; /* refused: nothing changed */
    }
    if (port == PORT_KC && isfinite(self->last_error)) {
        /* Bumpless: at the same error, bias + kc e stays what it was. */
        k[PARAM_BIAS] += (self->k[PARAM_KC] - k[PARAM_KC]) * self->last_error;
    }
    memcpy(self->k, k, sizeof k);
    return MC_OK;
}

/* State: the bias and the last error, as two doubles. */
static int32_t save_state(void *instance, uint8_t *buf, size_t cap, size_t *out_len, McErrorBuf err) {
    (void)err;
    const Controller *self = instance;
    double state[2] = {self->k[PARAM_BIAS], self->last_error};
    *out_len = sizeof state;
    if (cap < sizeof state) {
        return MC_ERR_BUFFER_TOO_SMALL;
    }
    memcpy(buf, state, sizeof state);
    return MC_OK;
}

static int32_t load_state(void *instance, const uint8_t *buf, size_t len, McErrorBuf err) {
    Controller *self = instance;
    double state[2];
    if (len != sizeof state) {
        set_error(err, "{{name}} state is 2 doubles");
        return MC_ERR;
    }
    memcpy(state, buf, sizeof state);
    if (!isfinite(state[0])) {
        set_error(err, "{{name}} state: the bias is not finite");
        return MC_ERR;
    }
    self->k[PARAM_BIAS] = state[0];
    self->last_error = state[1];
    return MC_OK;
}

static void destroy(void *instance) { free(instance); }

static const McPluginDescriptor DESCRIPTOR = {
    .abi_major = MC_ABI_MAJOR,
    .abi_minor = MC_ABI_MINOR,
    .size = sizeof(McPluginDescriptor),
    .port_desc_size = sizeof(McPortDesc),
    .name = "{{name}}",
    .version = "0.1.0",
    .description = "Proportional controller with bias: u = clamp(bias + kc (sp - y), u_min, u_max), bumpless (C)",
    .ports = PORTS,
    .n_ports = N_PORTS,
    .create = create,
    .port_shape = NULL, /* every shape is fixed */
    .step = step,
    .set_param = set_param,
    .set_mode = set_mode,
    .save_state = save_state,
    .load_state = load_state,
    .destroy = destroy,
};

const McPluginDescriptor *multicon_plugin_descriptor(void) { return &DESCRIPTOR; }
