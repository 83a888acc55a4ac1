/*
 * gain: an ACT plugin written in C against multicon.h, the example for C plugin authors.
 *
 *   y = clamp(gain * u + bias, lo, hi),   saturated = 1 when the clamp was active.
 *
 * Build (the test suite does this with the system compiler):
 *   cc -shared -fPIC -I sdk/include plugins/c-gain/gain.c -o libmulticon_act_gain.so
 * and put the library on the plugin path (MULTICON_PLUGIN_PATH or [system] plugin_path).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "multicon.h"

/* Port-table indices, and the order of each role's values in calls. */
enum { PORT_U, PORT_Y, PORT_SATURATED, PORT_GAIN, PORT_BIAS, PORT_LO, PORT_HI, N_PORTS };
enum { IN_U = 0 };
enum { OUT_Y = 0, OUT_SATURATED = 1 };
enum { PARAM_GAIN = 0, PARAM_BIAS, PARAM_LO, PARAM_HI, N_PARAMS };

typedef struct {
    double k[N_PARAMS]; /* gain, bias, lo, hi */
} Gain;

static const double DEFAULT_GAIN = 1.0, DEFAULT_BIAS = 0.0, DEFAULT_LO = -INFINITY, DEFAULT_HI = INFINITY;

#define SCALAR {MC_KIND_SCALAR, 1, 1}
#define FLAG {MC_KIND_FLAG, 1, 1}
static const McPortDesc PORTS[N_PORTS] = {
    {"u", MC_ROLE_INPUT, 0, SCALAR, 0, "", "input", NULL, 0},
    {"y", MC_ROLE_OUTPUT, 0, SCALAR, 0, "", "gain * u + bias, limited to [lo, hi]", NULL, 0},
    {"saturated", MC_ROLE_OUTPUT, 0, FLAG, 0, "", "1 while the output is at a limit", NULL, 0},
    {"gain", MC_ROLE_PARAMETER, 0, SCALAR, 0, "", "gain", &DEFAULT_GAIN, 1},
    {"bias", MC_ROLE_PARAMETER, 0, SCALAR, 0, "", "bias added after the gain", &DEFAULT_BIAS, 1},
    /* MC_PORT_NON_FINITE: a config may give -inf/inf (no limit); NaN is refused by check(). */
    {"lo", MC_ROLE_PARAMETER, MC_PORT_NON_FINITE, SCALAR, 0, "", "lower limit; -inf: none", &DEFAULT_LO, 1},
    {"hi", MC_ROLE_PARAMETER, MC_PORT_NON_FINITE, SCALAR, 0, "", "upper limit; inf: none", &DEFAULT_HI, 1},
};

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

/* Limits must be ordered; NaN anywhere is refused. */
static int check(const double k[N_PARAMS], McErrorBuf err) {
    for (int i = 0; i < N_PARAMS; i++) {
        if (isnan(k[i])) {
            set_error(err, "parameters must not be NaN");
            return MC_ERR;
        }
    }
    if (!isfinite(k[PARAM_GAIN]) || !isfinite(k[PARAM_BIAS])) {
        set_error(err, "gain and bias must be finite");
        return MC_ERR;
    }
    if (k[PARAM_LO] > k[PARAM_HI]) {
        char message[128];
        snprintf(message, sizeof message, "lo (%g) must not be above hi (%g)", k[PARAM_LO], k[PARAM_HI]);
        set_error(err, message);
        return MC_ERR;
    }
    return MC_OK;
}

static int32_t gain_create(const McValue *params, size_t n_params, const McHost *host, void **out, McErrorBuf err) {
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
    Gain *self = malloc(sizeof *self);
    if (self == NULL) {
        set_error(err, "out of memory");
        return MC_ERR;
    }
    memcpy(self->k, k, sizeof k);
    host_log(host, MC_LOG_DEBUG, "gain instance created");
    *out = self;
    return MC_OK;
}

static int32_t gain_step(void *instance, const McStepContext *ctx, McErrorBuf err) {
    const Gain *self = instance;
    if (ctx->n_inputs != 1 || ctx->n_outputs != 2) {
        set_error(err, "unexpected number of inputs or outputs");
        return MC_ERR;
    }
    double y = self->k[PARAM_GAIN] * ctx->inputs[IN_U].data[0] + self->k[PARAM_BIAS];
    double limited = fmin(fmax(y, self->k[PARAM_LO]), self->k[PARAM_HI]);
    ctx->outputs[OUT_Y].data[0] = limited;
    ctx->outputs[OUT_SATURATED].data[0] = limited != y ? 1.0 : 0.0;
    return MC_OK;
}

static int32_t gain_set_param(void *instance, uint32_t port, const McValue *value, McErrorBuf err) {
    Gain *self = instance;
    if (port < PORT_GAIN || port >= N_PORTS || value->len != 1) {
        set_error(err, "not a scalar parameter of gain");
        return MC_ERR;
    }
    double k[N_PARAMS];
    memcpy(k, self->k, sizeof k);
    k[port - PORT_GAIN] = value->data[0];
    if (check(k, err) != MC_OK) {
        return MC_ERR;
    }
    memcpy(self->k, k, sizeof k);
    return MC_OK;
}

static void gain_destroy(void *instance) { free(instance); }

static const McPluginDescriptor DESCRIPTOR = {
    .abi_major = MC_ABI_MAJOR,
    .abi_minor = MC_ABI_MINOR,
    .size = sizeof(McPluginDescriptor),
    .port_desc_size = sizeof(McPortDesc),
    .name = "gain",
    .version = "1.0.0",
    .description = "Gain with bias and limits (written in C)",
    .ports = PORTS,
    .n_ports = N_PORTS,
    .create = gain_create,
    .port_shape = NULL, /* every shape is fixed */
    .step = gain_step,
    .set_param = gain_set_param,
    .set_mode = NULL, /* no state to make bumpless */
    .save_state = NULL,
    .load_state = NULL,
    .destroy = gain_destroy,
};

const McPluginDescriptor *multicon_plugin_descriptor(void) { return &DESCRIPTOR; }
