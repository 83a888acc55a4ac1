/* Multicon ACT plugin ABI. Generated from sdk/src/abi.rs by cbindgen: do not edit. */

#ifndef MULTICON_H
#define MULTICON_H

#include <stddef.h>
#include <stdint.h>

// ABI major version. A host refuses plugins of any other major: a major bump changes or removes
// something a plugin or a host already relies on.
#define MC_ABI_MAJOR 1

// ABI minor version. A host accepts plugins whose minor is at most its own; a minor only
// appends (fields at the end of a struct, constants, flag bits), so what an older minor
// defined keeps its place and meaning. Put the minor you compiled against in
// `McPluginDescriptor.abi_minor`.
//
// - 0: the first.
// - 1: `McHost.period`, the sample period at create time.
// - 2: the port flag `MC_PORT_NON_FINITE`.
#define MC_ABI_MINOR 2

// Status: success.
#define MC_OK 0

// Status: failure; a message has been written into the error buffer.
#define MC_ERR 1

// Status of `save_state`: the buffer is too small; `*out_len` holds the size needed, and the
// host calls again with a buffer that large.
#define MC_ERR_BUFFER_TOO_SMALL 2

// Port role: read from the pool every step.
#define MC_ROLE_INPUT 0

// Port role: written to the pool every step.
#define MC_ROLE_OUTPUT 1

// Port role: given at create time, changeable on line through `set_param` where allowed.
#define MC_ROLE_PARAMETER 2

// Value kind: one `f64`.
#define MC_KIND_SCALAR 0

// Value kind: one `f64`, 0.0 for false and 1.0 for true (any non-zero reads as true).
#define MC_KIND_FLAG 1

// Value kind: `dim0` `f64`s.
#define MC_KIND_VECTOR 2

// Value kind: `dim0` rows by `dim1` columns, row-major.
#define MC_KIND_MATRIX 3

// Value kind: transfer function in powers of z^-1. `dim0` numerator coefficients, then `dim1`
// denominator coefficients, then the sample time in seconds: `dim0 + dim1 + 1` values.
#define MC_KIND_TRANSFER_FUNCTION 4

// Loop mode: the operator (or a fault) holds the outputs; controllers track.
#define MC_MODE_MANUAL 0

// Loop mode: controllers compute their outputs.
#define MC_MODE_AUTO 1

// Port flag (parameters): may only be given at create time; `set_param` is never called for it.
// Other bits of `McPortDesc.flags` are reserved: set them to 0.
#define MC_PORT_FIXED 1

// Port flag (parameters): NaN and ±infinity are meaningful values of this port (e.g. an
// infinite limit: no limit), which a config may give. Without it the host refuses a value that
// is not finite where a config, a schedule or an operator gives one. Hosts that predate the
// flag ignore it, and plugins that predate it get only finite values. Added in ABI 1.2.
#define MC_PORT_NON_FINITE 2

// The most numbers one value of a port may hold: 2^20 (8 MiB of `f64`). The host refuses a
// plugin whose port table, or whose instance's `port_shape` answer, asks for more, and a
// config value larger than that.
#define MC_MAX_PORT_VALUES (1 << 20)

// The most memory an instance may size from its parameters and its loop period (delay lines,
// histories, tables), in bytes: 64 MiB. A plugin refuses, in `create`, parameters that would
// need more; the host refuses an instance whose ports together hold more.
#define MC_MAX_INSTANCE_BYTES (64 << 20)

// Log level passed to `McHost.log`.
#define MC_LOG_ERROR 1

// Log level passed to `McHost.log`.
#define MC_LOG_WARN 2

// Log level passed to `McHost.log`.
#define MC_LOG_INFO 3

// Log level passed to `McHost.log`.
#define MC_LOG_DEBUG 4

// Log level passed to `McHost.log`.
#define MC_LOG_TRACE 5

// The kind and dimensions of a value.
//
// Scalar and flag: `dim0 = dim1 = 1`. Vector: `dim0` = length, `dim1 = 1`. Matrix: rows and
// columns. Transfer function: numerator and denominator lengths. In a port descriptor a zero
// dimension means "set per instance": the host asks the instance through `port_shape`.
typedef struct {
  // `MC_KIND_*`.
  uint32_t kind;
  // Vector length, matrix rows, or numerator length; 1 for scalars and flags.
  uint32_t dim0;
  // Matrix columns, or denominator length; 1 for scalars, flags and vectors.
  uint32_t dim1;
} McShape;

// One entry of a plugin's port table.
typedef struct {
  // The port's name: an identifier (letters, digits, `_`), unique in the table.
  const char *name;
  // `MC_ROLE_*`.
  uint32_t role;
  // `MC_PORT_*` bits.
  uint32_t flags;
  // Kind and dimensions; a zero dimension is set per instance (see `port_shape`).
  McShape shape;
  // Zero; keeps the pointers that follow aligned.
  uint32_t reserved;
  // Engineering unit, e.g. "degC", "%", "1/s"; empty when dimensionless.
  const char *unit;
  // One line for `multicon plugins NAME` and the operator's `ls`.
  const char *description;
  // Default value of inputs and parameters (`default_len` values, laid out as the shape says;
  // for a dynamic dimension it gives the default length). Null means zeros.
  const double *default_value;
  // Number of `f64`s at `default_value`.
  size_t default_len;
} McPortDesc;

// A read-only value: `len` `f64`s at `data`, laid out as `shape` says.
typedef struct {
  // Kind and dimensions of the value.
  McShape shape;
  // The numbers, owned by the host, valid for the call they are passed to. Null only when
  // `len` is 0.
  const double *data;
  // Number of `f64`s at `data`: as many as the shape needs (see `MC_KIND_*`).
  size_t len;
} McValue;

// Host log callback: `msg` is `len` bytes of UTF-8, not necessarily NUL-terminated.
typedef void (*McLogFn)(void *user, uint32_t level, const char *msg, size_t len);

// Services the host offers a plugin. Valid for the duration of the call it is passed to.
typedef struct {
  // Size of this struct as the host built it (fields are appended in later minors): read a
  // field only when `size` covers it.
  uint32_t size;
  // Zero; keeps `user` aligned.
  uint32_t reserved;
  // Opaque host pointer to pass back to the callbacks.
  void *user;
  // Log through the host: plugins do not print.
  McLogFn log;
  // Since minor 1 (read it only when `size` covers it): the sample period in seconds at
  // which the instance will be stepped, known at create time so that a plugin can size
  // period-dependent outputs or discretize a model before its first step. 0 when the host
  // does not step it at a fixed period (an instance in no loop, a device emulator that
  // steps in real time).
  double period;
} McHost;

// A host-owned buffer for an error message: the plugin writes at most `cap - 1` bytes of UTF-8
// and a terminating NUL.
typedef struct {
  // Where the message goes; may be null (then write nothing).
  char *ptr;
  // Size of the buffer at `ptr` in bytes, the terminating NUL included.
  size_t cap;
} McErrorBuf;

// Create an instance from its parameters: one value per parameter port, in port-table order
// (counting parameters only). On success store the instance in `*out_instance` and return
// `MC_OK`; refuse parameters with `MC_ERR` and the reason in `err`. `host` is valid for this
// call only (copy what you need, e.g. `period`).
typedef int32_t (*McCreateFn)(const McValue *params,
                              size_t n_params,
                              const McHost *host,
                              void **out_instance,
                              McErrorBuf err);

// The shape of port `port` (index in the whole port table) for this instance: asked once after
// `create` for every input and output whose declared shape has a zero dimension.
typedef int32_t (*McPortShapeFn)(void *instance, uint32_t port, McShape *out_shape);

// A value the plugin writes in place. The host allocates `len` `f64`s for the port's shape and
// fills them with the variable's current value before each call, so an output a plugin leaves
// alone keeps (holds) its value.
typedef struct {
  // Kind and dimensions of the output, as the port table (or `port_shape`) gave them.
  McShape shape;
  // The numbers to write, owned by the host, valid for the call they are passed to.
  double *data;
  // Number of `f64`s at `data`.
  size_t len;
} McValueMut;

// Everything a plugin sees in one call of `step` or `set_mode`, valid for that call only.
typedef struct {
  // Size of this struct as the host built it (fields are appended in later minors).
  uint32_t size;
  // `MC_MODE_AUTO` or `MC_MODE_MANUAL`; read any other value as manual.
  uint32_t mode;
  // Time of this tick in seconds since the start of the run (simulated or process time).
  double time;
  // The loop's sample period in seconds.
  double period;
  // Number of this tick of the loop, from 0.
  uint64_t tick;
  // One value per input port, in port-table order (counting inputs only).
  const McValue *inputs;
  // Number of values at `inputs`: the plugin's number of input ports.
  size_t n_inputs;
  // One value per output port, in port-table order (counting outputs only), each pre-filled
  // with its variable's current value: an output left alone holds.
  const McValueMut *outputs;
  // Number of values at `outputs`: the plugin's number of output ports.
  size_t n_outputs;
  // The host's services (the log) for this call.
  const McHost *host;
} McStepContext;

// One sample: read `ctx.inputs`, write `ctx.outputs`. An `MC_ERR` holds the instance's outputs,
// stops stepping it and puts its loop in manual, so fail only when the outputs cannot be trusted.
// Must not block, and should not allocate.
typedef int32_t (*McStepFn)(void *instance, const McStepContext *ctx, McErrorBuf err);

// Change parameter `port` (index in the whole port table) on line; reject with `MC_ERR` and a
// reason, leaving the instance unchanged. Called at a tick boundary, never for a fixed port.
typedef int32_t (*McSetParamFn)(void *instance, uint32_t port, const McValue *value, McErrorBuf err);

// The loop changes mode. `ctx` carries the current inputs and outputs (for bumpless transfer).
typedef int32_t (*McSetModeFn)(void *instance,
                               uint32_t mode,
                               const McStepContext *ctx,
                               McErrorBuf err);

// Write the instance's state into `buf`. With too small a `cap`, return
// `MC_ERR_BUFFER_TOO_SMALL` and set `*out_len` to the size needed.
typedef int32_t (*McSaveStateFn)(void *instance,
                                 uint8_t *buf,
                                 size_t cap,
                                 size_t *out_len,
                                 McErrorBuf err);

// Restore state written by `save_state` of the same plugin version into an instance created
// with the same parameters; refuse bytes of another size or meaning with `MC_ERR` and a reason.
typedef int32_t (*McLoadStateFn)(void *instance, const uint8_t *buf, size_t len, McErrorBuf err);

// Free the instance; the host calls nothing on it afterwards.
typedef void (*McDestroyFn)(void *instance);

// What a plugin exports: its versions, its port table and its functions. It and everything it
// points to must live as long as the library is loaded. Function pointers may only be null
// where noted. Version 1.0 of the ABI has exactly these fields; later minors append.
typedef struct {
  // `MC_ABI_MAJOR` as the plugin was compiled.
  uint32_t abi_major;
  // The ABI minor the plugin was written for (`MC_ABI_MINOR`, or lower for a plugin that uses
  // nothing a later minor added): a host of an older minor refuses it.
  uint32_t abi_minor;
  // `sizeof(McPluginDescriptor)` as the plugin was compiled.
  uint32_t size;
  // `sizeof(McPortDesc)` as the plugin was compiled: the stride of `ports`.
  uint32_t port_desc_size;
  // The name configs use (`plugin = "NAME"`); the library file is `libmulticon_act_NAME.so`.
  const char *name;
  // The plugin's own version, e.g. "1.2.0", shown by `multicon plugins` and kept with runs.
  const char *version;
  // One line for `multicon plugins`.
  const char *description;
  // The port table: `n_ports` entries, `port_desc_size` bytes apart.
  const McPortDesc *ports;
  // Number of entries in `ports`.
  size_t n_ports;
  // Must not be null.
  McCreateFn create;
  // May be null when no port has a dynamic dimension.
  McPortShapeFn port_shape;
  // Must not be null.
  McStepFn step;
  // May be null when no parameter can change on line.
  McSetParamFn set_param;
  // May be null when the plugin ignores mode changes.
  McSetModeFn set_mode;
  // May be null for a stateless plugin.
  McSaveStateFn save_state;
  // May be null for a stateless plugin.
  McLoadStateFn load_state;
  // Must not be null.
  McDestroyFn destroy;
} McPluginDescriptor;

#endif  /* MULTICON_H */

/* The one symbol a plugin exports. */
#define MC_DESCRIPTOR_SYMBOL "multicon_plugin_descriptor"

#ifdef __cplusplus
extern "C" {
#endif
const McPluginDescriptor *multicon_plugin_descriptor(void);
#ifdef __cplusplus
}
#endif
