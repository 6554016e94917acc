/* The FMU binary a host loads: it makes the Python the FMU was built with available, then
 * loads pythonfmu's binary beside it (<id>.pythonfmu.so) and forwards every FMI 2.0 call
 * (compiled with -DFMI3: pythonfmu3's binary and every FMI 3.0 call).
 *
 * pythonfmu's binary refers to libpython's symbols (a data symbol, _Py_NoneStruct, among
 * them) without naming libpython as a dependency: a C/C++ host that dlopen()s it fails at
 * relocation, and numpy's extension modules need libpython in the process's global scope
 * while a host loads an FMU with RTLD_LOCAL. So, on the first call that needs the FMU:
 *   - if the process has a Python already (a Python host: FMPy, libcosimpy, our master),
 *     nothing is loaded: pythonfmu runs in that interpreter, as before;
 *   - else libpython is dlopen()ed with RTLD_GLOBAL (FCSMPC_LIBPYTHON, else the path recorded
 *     at build) and PYTHONPATH gets the site-packages of the interpreter that built the FMU
 *     (FCSMPC_PYTHONPATH, else the recorded ones) in front of what it holds, and PYTHONHOME,
 *     unless set, its prefix (FCSMPC_PYTHONHOME, else the recorded one: the standard library).
 * What fails (no libpython there, no pythonfmu binary) is said through the host's logger in
 * fmi2Instantiate, which returns NULL: no segfault, no silent exit. Every call on a NULL
 * instance returns fmi2Error.
 *
 * Compiled by fmus/loader.py at build time with -DLIBPYTHON="..." -DPYTHONPATH_="..."
 * -DPYTHONHOME_="..." (and -DFMI3 for an FMI 3.0 FMU).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef FMI3
#include "fmi3Functions.h"
#else
#include "fmi2Functions.h"
#endif

#ifndef LIBPYTHON
#error "compile with -DLIBPYTHON=\"/path/to/libpython3.x.so\""
#endif
#ifndef PYTHONPATH_
#define PYTHONPATH_ ""
#endif
#ifndef PYTHONHOME_
#define PYTHONHOME_ ""
#endif

#ifdef FMI3
/* FMI 3.0: every function but fmi3GetVersion and the fmi3Instantiate* ones takes the
   instance first. Each is a trampoline: a NULL instance (a host going on after a failed
   instantiate) returns fmi3Error, else it jumps to pythonfmu3's function with the caller's
   registers and stack untouched (x86_64 System V), so no signature is repeated here. */
#define TRAMPOLINED(X) \
    X(fmi3SetDebugLogging) X(fmi3FreeInstance) X(fmi3EnterInitializationMode) \
    X(fmi3ExitInitializationMode) X(fmi3EnterEventMode) X(fmi3Terminate) X(fmi3Reset) \
    X(fmi3GetFloat32) X(fmi3GetFloat64) X(fmi3GetInt8) X(fmi3GetUInt8) X(fmi3GetInt16) \
    X(fmi3GetUInt16) X(fmi3GetInt32) X(fmi3GetUInt32) X(fmi3GetInt64) X(fmi3GetUInt64) \
    X(fmi3GetBoolean) X(fmi3GetString) X(fmi3GetBinary) X(fmi3GetClock) X(fmi3SetFloat32) \
    X(fmi3SetFloat64) X(fmi3SetInt8) X(fmi3SetUInt8) X(fmi3SetInt16) X(fmi3SetUInt16) \
    X(fmi3SetInt32) X(fmi3SetUInt32) X(fmi3SetInt64) X(fmi3SetUInt64) X(fmi3SetBoolean) \
    X(fmi3SetString) X(fmi3SetBinary) X(fmi3SetClock) X(fmi3GetNumberOfVariableDependencies) \
    X(fmi3GetVariableDependencies) X(fmi3GetFMUState) X(fmi3SetFMUState) X(fmi3FreeFMUState) \
    X(fmi3SerializedFMUStateSize) X(fmi3SerializeFMUState) X(fmi3DeserializeFMUState) \
    X(fmi3GetDirectionalDerivative) X(fmi3GetAdjointDerivative) X(fmi3EnterConfigurationMode) \
    X(fmi3ExitConfigurationMode) X(fmi3GetIntervalDecimal) X(fmi3GetIntervalFraction) \
    X(fmi3GetShiftDecimal) X(fmi3GetShiftFraction) X(fmi3SetIntervalDecimal) \
    X(fmi3SetIntervalFraction) X(fmi3SetShiftDecimal) X(fmi3SetShiftFraction) \
    X(fmi3EvaluateDiscreteStates) X(fmi3UpdateDiscreteStates) X(fmi3EnterContinuousTimeMode) \
    X(fmi3CompletedIntegratorStep) X(fmi3SetTime) X(fmi3SetContinuousStates) \
    X(fmi3GetContinuousStateDerivatives) X(fmi3GetEventIndicators) X(fmi3GetContinuousStates) \
    X(fmi3GetNominalsOfContinuousStates) X(fmi3GetNumberOfEventIndicators) \
    X(fmi3GetNumberOfContinuousStates) X(fmi3EnterStepMode) X(fmi3GetOutputDerivatives) \
    X(fmi3DoStep) X(fmi3ActivateModelPartition)

__attribute__((visibility("hidden"), used)) int fcsmpc_error(void) { return fmi3Error; }

#define POINTER(name) __attribute__((visibility("hidden"))) void *p_##name = (void *)fcsmpc_error;
TRAMPOLINED(POINTER)
static fmi3InstantiateCoSimulationTYPE *p_fmi3InstantiateCoSimulation;
#define LOOKUP_ALL LOOKUP(fmi3InstantiateCoSimulation) TRAMPOLINED(LOOKUP)

#define TRAMPOLINE(name) __asm__( \
    ".text\n.globl " #name "\n.type " #name ", @function\n" #name ":\n" \
    "\ttest %rdi, %rdi\n\tjz fcsmpc_error\n\tjmp *p_" #name "(%rip)\n.size " #name ", .-" #name "\n");
TRAMPOLINED(TRAMPOLINE)
#else
#define FORWARDED(X) \
    X(fmi2SetDebugLogging) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) \
    X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) \
    X(fmi2GetStringStatus)

#define POINTER(name) static name##TYPE *p_##name;
FORWARDED(POINTER)
#define LOOKUP_ALL FORWARDED(LOOKUP)
#endif

static void (*p_finalize)(void);  /* pythonfmu's finalizePythonInterpreter */

static int loaded;            /* 1: every pointer set */
static char why[8192];        /* what failed, for the log */

static void finalize_at_exit(void) { p_finalize(); }

static void load(void) {
    if (loaded) return;
    why[0] = '\0';
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {   /* no Python in this process yet */
        const char *lib = getenv("FCSMPC_LIBPYTHON");
        if (!lib || !*lib) lib = LIBPYTHON;
        if (!dlopen(lib, RTLD_NOW | RTLD_GLOBAL)) {
            snprintf(why, sizeof why, "cannot load the Python this FMU was built with (%s): %s; set "
                     "FCSMPC_LIBPYTHON to a libpython of the same version, and FCSMPC_PYTHONPATH to "
                     "site-packages holding numpy and scipy", lib, dlerror());
            return;
        }
        /* the standard library of that Python: found from its prefix, not from the host's
           executable (FCSMPC_PYTHONHOME, else the prefix recorded at build) */
        const char *home = getenv("FCSMPC_PYTHONHOME");
        if (!home || !*home) home = PYTHONHOME_;
        if (*home && !getenv("PYTHONHOME")) setenv("PYTHONHOME", home, 1);
        const char *path = getenv("FCSMPC_PYTHONPATH");
        if (!path) path = PYTHONPATH_;
        const char *old = getenv("PYTHONPATH");
        if (*path) {
            size_t n = strlen(path) + (old ? strlen(old) + 2 : 1);
            char *value = malloc(n);
            if (value) {
                snprintf(value, n, "%s%s%s", path, old && *old ? ":" : "", old && *old ? old : "");
                setenv("PYTHONPATH", value, 1);
                free(value);
            }
        }
    }
    Dl_info self;
    if (!dladdr((void *)&load, &self) || !self.dli_fname) {
        snprintf(why, sizeof why, "cannot find this FMU binary's own path (dladdr)");
        return;
    }
    char real[4096];
    size_t n = strlen(self.dli_fname);
    if (n < 3 || n + 16 > sizeof real) {
        snprintf(why, sizeof why, "unexpected binary path %s", self.dli_fname);
        return;
    }
    memcpy(real, self.dli_fname, n - 3);           /* ".../<id>.so" -> ".../<id>.pythonfmu.so" */
    strcpy(real + n - 3, ".pythonfmu.so");
    void *h = dlopen(real, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
        snprintf(why, sizeof why, "cannot load pythonfmu's binary %s: %s", real, dlerror());
        return;
    }
#define LOOKUP(name) { \
        void *f = dlsym(h, #name); \
        if (!f) { snprintf(why, sizeof why, "%s has no %s", real, #name); return; } \
        *(void **)&p_##name = f; }
    LOOKUP_ALL
    /* pythonfmu 0.7.0 at process exit: its global std::shared_ptr<PyState> is destroyed by
       the exit handlers, then its destructor function finalizePythonInterpreter() assigns
       to it again, a use-after-free that corrupts the heap when the binary is still loaded
       at exit (it always is here: it is never dlclose()d; Ecos keeps FMUs loaded too). An
       exit handler registered now, after pythonfmu's, runs before that destructor and
       calls finalizePythonInterpreter() while the pointer is alive; afterwards it is null
       and the second call does nothing. This binary is pinned (RTLD_NODELETE) so that the
       handler stays valid when the host unloads it. */
    *(void **)&p_finalize = dlsym(h, "finalizePythonInterpreter");
    if (p_finalize && dlopen(self.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE))
        atexit(finalize_at_exit);
    loaded = 1;
}

#ifdef FMI3
FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

static void say(fmi3LogMessageCallback log, fmi3InstanceEnvironment env, const char *text) {
    if (log) log(env, fmi3Fatal, "logStatusFatal", text);
    else fprintf(stderr, "FMU: %s\n", text);
}

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible, fmi3Boolean logging,
    fmi3Boolean event_mode, fmi3Boolean early_return, const fmi3ValueReference required[], size_t n_required,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {
    load();
    if (!loaded) { say(log, env, why); return NULL; }
    /* pythonfmu3, like pythonfmu, would crash on a folder without its slavemodule.txt */
    char check[4200];
    size_t n = resources ? strlen(resources) : 0;
    snprintf(check, sizeof check, "%s%sslavemodule.txt", resources ? resources : "",
             n && resources[n - 1] != '/' ? "/" : "");
    FILE *f = resources ? fopen(check, "r") : NULL;
    if (!f) {
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation: resourcePath %s is not this FMU's "
                 "resources folder (a folder holding slavemodule.txt)", resources ? resources : "(null)");
        say(log, env, why);
        return NULL;
    }
    fclose(f);
    return p_fmi3InstantiateCoSimulation(name, token, resources, visible, logging, event_mode, early_return,
                                         required, n_required, env, log, update);
}

/* the model description offers co-simulation only */
FMI3_Export fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
    fmi3Boolean visible, fmi3Boolean logging, fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    (void)name; (void)token; (void)resources; (void)visible; (void)logging;
    say(log, env, "this FMU is co-simulation only (no model exchange)");
    return NULL;
}

FMI3_Export fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token,
    fmi3String resources, fmi3Boolean visible, fmi3Boolean logging, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3ClockUpdateCallback clock_update, fmi3LockPreemptionCallback lock,
    fmi3UnlockPreemptionCallback unlock) {
    (void)name; (void)token; (void)resources; (void)visible; (void)logging; (void)clock_update;
    (void)lock; (void)unlock;
    say(log, env, "this FMU is co-simulation only (no scheduled execution)");
    return NULL;
}
#else
FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

/* The folder a resources URI names: "file:///p", "file://localhost/p" and "file:/p", with
   every %XX decoded (pythonfmu strips "file://" and decodes %20 only). 0 if not a file URI. */
static int uri_path(const char *uri, char *out, size_t size) {
    const char *p;
    if (!uri) return 0;
    if (!strncmp(uri, "file://localhost/", 17)) p = uri + 16;
    else if (!strncmp(uri, "file:///", 8)) p = uri + 7;
    else if (!strncmp(uri, "file:/", 6)) p = uri + 5;
    else return 0;
    size_t n = 0;
    for (; *p && n + 1 < size; p++) {
        unsigned x;
        if (p[0] == '%' && p[1] && p[2] && sscanf(p + 1, "%2x", &x) == 1) { out[n++] = (char)x; p += 2; }
        else out[n++] = *p;
    }
    out[n] = '\0';
    return *p == '\0';
}

static void say(const fmi2CallbackFunctions *cb, fmi2String name, const char *text) {
    if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Fatal, "logStatusFatal", "%s", text);
    else fprintf(stderr, "%s: %s\n", name ? name : "FMU", text);
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                          fmi2String resources, const fmi2CallbackFunctions *cb,
                                          fmi2Boolean visible, fmi2Boolean logging) {
    load();
    if (!loaded) { say(cb, name, why); return NULL; }
    /* pythonfmu 0.7.0 crashes (a call through NULL) when the resources folder does not hold
       its slavemodule.txt: check first, and hand it a URI it reads right */
    char path[4096], check[4200], uri[4200];
    FILE *f = NULL;
    if (uri_path(resources, path, sizeof path)) {
        snprintf(check, sizeof check, "%s/slavemodule.txt", path);
        f = fopen(check, "r");
    }
    if (!f) {
        snprintf(why, sizeof why, "fmi2Instantiate: fmuResourceLocation %s is not this FMU's "
                 "resources folder (a file: URI of a folder holding slavemodule.txt)",
                 resources ? resources : "(null)");
        say(cb, name, why);
        return NULL;
    }
    fclose(f);
    snprintf(uri, sizeof uri, "file://%s", path);
    return p_fmi2Instantiate(name, type, guid, uri, cb, visible, logging);
}

/* every other call is made on an instance. A host that goes on after fmi2Instantiate
   returned NULL (Ecos 0.7.2 calls fmi2SetupExperiment on it) gets fmi2Error, not a segfault
   in pythonfmu's binary */
#define CALL(name, ...) return loaded && c ? p_##name(__VA_ARGS__) : fmi2Error

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { CALL(fmi2SetDebugLogging, c, on, n, cats); }
FMI2_Export void fmi2FreeInstance(fmi2Component c) { if (loaded && c) p_fmi2FreeInstance(c); }
FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real t0, fmi2Boolean stop_defined, fmi2Real stop) { CALL(fmi2SetupExperiment, c, tol_defined, tol, t0, stop_defined, stop); }
FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) { CALL(fmi2EnterInitializationMode, c); }
FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) { CALL(fmi2ExitInitializationMode, c); }
FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) { CALL(fmi2Terminate, c); }
FMI2_Export fmi2Status fmi2Reset(fmi2Component c) { CALL(fmi2Reset, c); }
FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) { CALL(fmi2GetReal, c, vr, n, v); }
FMI2_Export fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { CALL(fmi2GetInteger, c, vr, n, v); }
FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { CALL(fmi2GetBoolean, c, vr, n, v); }
FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { CALL(fmi2GetString, c, vr, n, v); }
FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) { CALL(fmi2SetReal, c, vr, n, v); }
FMI2_Export fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { CALL(fmi2SetInteger, c, vr, n, v); }
FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { CALL(fmi2SetBoolean, c, vr, n, v); }
FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { CALL(fmi2SetString, c, vr, n, v); }
FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { CALL(fmi2GetFMUstate, c, s); }
FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { CALL(fmi2SetFMUstate, c, s); }
FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { CALL(fmi2FreeFMUstate, c, s); }
FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { CALL(fmi2SerializedFMUstateSize, c, s, n); }
FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { CALL(fmi2SerializeFMUstate, c, s, b, n); }
FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { CALL(fmi2DeSerializeFMUstate, c, b, n, s); }
FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) { CALL(fmi2GetDirectionalDerivative, c, u, nu, z, nz, dv, dz); }
FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], const fmi2Real v[]) { CALL(fmi2SetRealInputDerivatives, c, vr, n, order, v); }
FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real v[]) { CALL(fmi2GetRealOutputDerivatives, c, vr, n, order, v); }
FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) { CALL(fmi2DoStep, c, t, h, no_prior); }
FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) { CALL(fmi2CancelStep, c); }
FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { CALL(fmi2GetStatus, c, k, v); }
FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { CALL(fmi2GetRealStatus, c, k, v); }
FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { CALL(fmi2GetIntegerStatus, c, k, v); }
FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { CALL(fmi2GetBooleanStatus, c, k, v); }
FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { CALL(fmi2GetStringStatus, c, k, v); }
#endif
