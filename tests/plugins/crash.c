/*
 * crash: a test plugin that fails on command, for the isolation tests (tests/tests/e2e/isolate.rs).
 *
 *   y = gain * u,   count = the steps taken so far (its state: save_state/load_state carry it).
 *
 * The parameter `fail`, settable on line, decides what the next step does:
 *   0 steps normally; 1 dereferences a null pointer (SIGSEGV); 2 calls abort() (SIGABRT);
 *   3 spins forever; 4 exits the process with status 7; 5 prints to standard output and steps
 *   normally; 6 refuses the step with an error (the process lives on); 7 steps normally but
 *   refuses to save its state.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "multicon.h"

enum { PORT_U, PORT_Y, PORT_COUNT, PORT_GAIN, PORT_FAIL, N_PORTS };
enum { FAIL_NONE, FAIL_SEGFAULT, FAIL_ABORT, FAIL_SPIN, FAIL_EXIT, FAIL_PRINT, FAIL_ERROR, FAIL_NO_SAVE, N_FAILS };

typedef struct {
    double gain;
    int fail;
    uint64_t count;
} Crash;

static const double DEFAULT_GAIN = 1.0, DEFAULT_FAIL = 0.0;

#define SCALAR {MC_KIND_SCALAR, 1, 1}
static const McPortDesc PORTS[N_PORTS] = {
    {"u", MC_ROLE_INPUT, 0, SCALAR, 0, "", "input", NULL, 0},
    {"y", MC_ROLE_OUTPUT, 0, SCALAR, 0, "", "gain * u", NULL, 0},
    {"count", MC_ROLE_OUTPUT, 0, SCALAR, 0, "", "steps taken (the saved state)", NULL, 0},
    {"gain", MC_ROLE_PARAMETER, 0, SCALAR, 0, "", "gain", &DEFAULT_GAIN, 1},
    {"fail", MC_ROLE_PARAMETER, 0, SCALAR, 0, "", "what the next step does (0: step)", &DEFAULT_FAIL, 1},
};

static void set_error(McErrorBuf err, const char *message) {
    if (err.ptr != NULL && err.cap > 0) {
        snprintf(err.ptr, err.cap, "%s", message);
    }
}

/* `fail` must be one of the commands. */
static int read_fail(double value, int *fail, McErrorBuf err) {
    if (!(value >= 0 && value < N_FAILS) || value != (int)value) {
        set_error(err, "fail must be a whole number from 0 to 7");
        return MC_ERR;
    }
    *fail = (int)value;
    return MC_OK;
}

static int32_t crash_create(const McValue *params, size_t n_params, const McHost *host, void **out, McErrorBuf err) {
    (void)host;
    if (n_params != 2 || params[0].len != 1 || params[1].len != 1) {
        set_error(err, "expected the scalars gain and fail");
        return MC_ERR;
    }
    Crash *self = calloc(1, sizeof *self);
    if (self == NULL) {
        set_error(err, "out of memory");
        return MC_ERR;
    }
    self->gain = params[0].data[0];
    if (read_fail(params[1].data[0], &self->fail, err) != MC_OK) {
        free(self);
        return MC_ERR;
    }
    *out = self;
    return MC_OK;
}

static void write_outputs(const Crash *self, const McStepContext *ctx) {
    ctx->outputs[0].data[0] = self->gain * ctx->inputs[0].data[0];
    ctx->outputs[1].data[0] = (double)self->count;
}

static int32_t crash_step(void *instance, const McStepContext *ctx, McErrorBuf err) {
    Crash *self = instance;
    switch (self->fail) {
    case FAIL_SEGFAULT: {
        volatile int *volatile nowhere = NULL;
        *nowhere = 1;
        break;
    }
    case FAIL_ABORT:
        abort();
    case FAIL_SPIN: {
        volatile int forever = 1;
        while (forever) {
        }
        break;
    }
    case FAIL_EXIT:
        _Exit(7);
    case FAIL_PRINT:
        for (int i = 0; i < 100; i++) {
            printf("crash: a plugin that prints to standard output (line %d)\n", i);
        }
        fflush(stdout);
        break;
    case FAIL_ERROR:
        set_error(err, "asked to fail (fail = 6)");
        return MC_ERR;
    default:
        break;
    }
    self->count += 1;
    write_outputs(self, ctx);
    return MC_OK;
}

static int32_t crash_set_mode(void *instance, uint32_t mode, const McStepContext *ctx, McErrorBuf err) {
    (void)mode;
    (void)err;
    write_outputs(instance, ctx);
    return MC_OK;
}

static int32_t crash_set_param(void *instance, uint32_t port, const McValue *value, McErrorBuf err) {
    Crash *self = instance;
    if (value->len != 1) {
        set_error(err, "every parameter is a scalar");
        return MC_ERR;
    }
    switch (port) {
    case PORT_GAIN:
        self->gain = value->data[0];
        return MC_OK;
    case PORT_FAIL:
        return read_fail(value->data[0], &self->fail, err);
    default:
        set_error(err, "not a parameter of crash");
        return MC_ERR;
    }
}

static int32_t crash_save_state(void *instance, uint8_t *buf, size_t cap, size_t *out_len, McErrorBuf err) {
    const Crash *self = instance;
    if (self->fail == FAIL_NO_SAVE) {
        set_error(err, "asked not to save (fail = 7)");
        return MC_ERR;
    }
    *out_len = sizeof self->count;
    if (cap < sizeof self->count) {
        return MC_ERR_BUFFER_TOO_SMALL;
    }
    memcpy(buf, &self->count, sizeof self->count);
    return MC_OK;
}

static int32_t crash_load_state(void *instance, const uint8_t *buf, size_t len, McErrorBuf err) {
    Crash *self = instance;
    if (len != sizeof self->count) {
        set_error(err, "the state of crash is its 8-byte step count");
        return MC_ERR;
    }
    memcpy(&self->count, buf, sizeof self->count);
    return MC_OK;
}

static void crash_destroy(void *instance) { free(instance); }

static const McPluginDescriptor DESCRIPTOR = {
    .abi_major = MC_ABI_MAJOR,
    .abi_minor = MC_ABI_MINOR,
    .size = sizeof(McPluginDescriptor),
    .port_desc_size = sizeof(McPortDesc),
    .name = "crash",
    .version = "1.0.0",
    .description = "Crashes, hangs or fails on command (isolation tests)",
    .ports = PORTS,
    .n_ports = N_PORTS,
    .create = crash_create,
    .port_shape = NULL,
    .step = crash_step,
    .set_param = crash_set_param,
    .set_mode = crash_set_mode,
    .save_state = crash_save_state,
    .load_state = crash_load_state,
    .destroy = crash_destroy,
};

const McPluginDescriptor *multicon_plugin_descriptor(void) { return &DESCRIPTOR; }
