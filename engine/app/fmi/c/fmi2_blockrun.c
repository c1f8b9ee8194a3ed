/* The FMI 2.0 co-simulation interface of a blockrun diagram exported by
   `blockrun export fmu` (docs/fmi.md). This file is the same for every FMU; the diagram's
   code is model.c (generated: br_step, br_observe, br_run_chunk) and its variables and
   initial values are model_data.h (generated).

   The FMU steps with the diagram's fixed step dt (simulation.dt): a communication step
   must be a whole number of steps, and a communication point the FMU's own time k * dt.
   Parameters are the diagram's top-level params. Those the exporter found settable (see
   engine/app/fmi/tunable.py) are held in P and can be set before fmi2ExitInitializationMode,
   checked by the rules --set applies; br_derive (model_data.h) then computes from them the
   rest of P, the values model.c reads at run time (a gain Iz - Iy, the calculated params),
   and the values a block checks are checked. The other params are compiled into model.c and
   can only be "set" to their exported value (export again with --set). */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <fenv.h>
#include <stdint.h>

#include "fmi2Functions.h"
#include "model.c"

/* what --set checks of a value: > lower (>= unless strict), < upper, a whole number, finite;
   `where` is the block param it comes from */
typedef struct { double lower; int lower_strict; double upper; int upper_strict; int whole; int finite;
                 const char *where; } Rule;
enum { PARAM_FIXED = 0, PARAM_SETTABLE = 1, PARAM_CALCULATED = 2 };

#include "model_data.h"

#define ALLOC(n) ((n) > 0 ? (n) : 1)

enum { KIND_HOST = 0, KIND_SIGNAL = 1, KIND_PARAM = 2 };
enum { TYPE_REAL = 0, TYPE_INTEGER = 1, TYPE_BOOLEAN = 2 };
enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_TERMINATED, MODE_ERROR };

typedef struct {
    double X[ALLOC(BR_NX)], XD[ALLOC(BR_NXD)], H[ALLOC(BR_NHELD)], HOST[ALLOC(BR_NHOST)];
    int64_t k;
} Snapshot;

typedef struct {
    Snapshot s;
    double S[ALLOC(BR_NSIG)];
    double P[ALLOC(BR_NP)];    /* the settable parameters, then what br_derive computes from them */
    int observed;              /* S holds the signals of the current step and inputs */
    int mode;
    int logging;
    char *name;
    fmi2CallbackFunctions cb;
} Instance;

static const char *const type_names[] = {"Real", "Integer", "Boolean"};

static void say(Instance *in, fmi2Status status, const char *category, const char *fmt, ...) {
    char text[1024], escaped[2048];
    size_t i, j = 0;
    va_list ap;
    if (in == NULL || in->cb.logger == NULL) return;
    if (status == fmi2OK && !in->logging) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    for (i = 0; text[i] && j + 2 < sizeof escaped; i++) {  /* the logger reads a format string */
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = 0;
    in->cb.logger(in->cb.componentEnvironment, in->name ? in->name : "?", status, category, escaped);
}

static fmi2Status refuse(Instance *in, const char *fmt, const char *what) {
    say(in, fmi2Error, "logStatusError", fmt, what);
    return fmi2Error;
}

static void initial_state(Instance *in) {
    int i;
    memset(&in->s, 0, sizeof in->s);
    if (BR_NX) memcpy(in->s.X, br_x0, sizeof(double) * BR_NX);
    if (BR_NXD) memcpy(in->s.XD, br_xd0, sizeof(double) * BR_NXD);
    if (BR_NHOST) memcpy(in->s.HOST, br_host0, sizeof(double) * BR_NHOST);
    for (i = 0; i < BR_NX0_PARAM; i++) in->s.X[br_x0_param[i].x] = in->P[br_x0_param[i].slot];
    in->observed = 0;
}

static void default_parameters(Instance *in) {
    int i;
    for (i = 0; i < BR_NPARAM; i++)
        if (br_params[i].how == PARAM_SETTABLE) in->P[br_params[i].slot] = br_param0[i];
    br_derive(in->P);
}

static double parameter_value(const Instance *in, int i) {
    return br_params[i].how == PARAM_FIXED ? br_param0[i] : in->P[br_params[i].slot];
}

/* Whether v breaks rule r; if so, why (into why[n]). */
static int broken(const Rule *r, double v, char *why, size_t n) {
    if (isnan(v)) snprintf(why, n, "it must be a number");
    else if ((r->finite || r->whole) && !isfinite(v)) snprintf(why, n, "it must be a finite number");
    else if (v < r->lower || (r->lower_strict && v == r->lower))
        snprintf(why, n, "it must be %s %.17g", r->lower_strict ? ">" : ">=", r->lower);
    else if (v > r->upper || (r->upper_strict && v == r->upper))
        snprintf(why, n, "it must be %s %.17g", r->upper_strict ? "<" : "<=", r->upper);
    else if (r->whole && v != floor(v)) snprintf(why, n, "it must be a whole number");
    else return 0;
    return 1;
}

#define AS_SET_REFUSES "as 'blockrun run --set %s=%.17g' refuses it"

/* Parameter i (variable `name`) set to `value` before initialisation, or refused with the words
   of --set, leaving every parameter as it was. */
static fmi2Status set_parameter(Instance *in, int i, const char *name, double value) {
    char why[256];
    double saved[ALLOC(BR_NP)];
    int c, fe;
    if (br_params[i].how == PARAM_CALCULATED)
        return refuse(in, "parameter '%s' is calculated from other parameters (its causality is "
                      "calculatedParameter): set those instead", name);
    if (br_params[i].how == PARAM_FIXED) {
        if (value == br_param0[i]) return fmi2OK;
        say(in, fmi2Error, "logStatusError", "parameter '%s' = %.17g refused: it is compiled into this FMU's code as "
            "%.17g; export it again with 'blockrun export fmu DIAGRAM.yaml --set %s=VALUE' to change it", name, value,
            br_param0[i], name);
        return fmi2Error;
    }
    if (broken(&br_params[i].rule, value, why, sizeof why)) {
        say(in, fmi2Error, "logStatusError", "parameter '%s' = %.17g refused: %s (%s, " AS_SET_REFUSES ")", name,
            value, why, br_params[i].rule.where[0] ? br_params[i].rule.where : "the diagram", name, value);
        return fmi2Error;
    }
    memcpy(saved, in->P, sizeof saved);
    in->P[br_params[i].slot] = value;
    /* --set evaluates the params' formulas with every floating-point error raised (1 / m with
       m = 0 is refused there, not made infinite): the same here, from the IEEE flags */
    feclearexcept(FE_DIVBYZERO | FE_OVERFLOW | FE_INVALID);
    br_derive(in->P);
    fe = fetestexcept(FE_DIVBYZERO | FE_OVERFLOW | FE_INVALID);
    if (fe) {
        memcpy(in->P, saved, sizeof saved);
        say(in, fmi2Error, "logStatusError", "parameter '%s' = %.17g refused: a value the diagram computes from it "
            "cannot be evaluated: %s (" AS_SET_REFUSES ")", name, value,
            fe & FE_DIVBYZERO ? "divide by zero" : fe & FE_OVERFLOW ? "overflow" : "invalid value", name, value);
        return fmi2Error;
    }
    for (c = 0; c < BR_NCHECKS; c++) {
        double v = in->P[br_checks[c].slot];
        if (broken(&br_checks[c].rule, v, why, sizeof why)) {
            memcpy(in->P, saved, sizeof saved);
            say(in, fmi2Error, "logStatusError", "parameter '%s' = %.17g refused: it makes %s = %.17g, and %s ("
                AS_SET_REFUSES ")", name, value, br_checks[c].rule.where, v, why, name, value);
            return fmi2Error;
        }
    }
    for (c = BR_NTUNABLE; c < BR_NP; c++) {
        if (isnan(in->P[c])) {
            memcpy(in->P, saved, sizeof saved);
            say(in, fmi2Error, "logStatusError", "parameter '%s' = %.17g refused: a value the diagram computes from "
                "it is not a number (" AS_SET_REFUSES ")", name, value, name, value);
            return fmi2Error;
        }
    }
    initial_state(in);  /* before initialisation: an initial state may be this parameter */
    return fmi2OK;
}

static const double *signals(Instance *in) {
    if (!in->observed) {
        br_observe((double)in->s.k * BR_DT, in->s.k, in->s.X, in->s.XD, in->s.H, in->s.HOST, in->P, in->S);
        in->observed = 1;
    }
    return in->S;
}

/* -- common functions ------------------------------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *in = (Instance *)c;
    (void)nCategories; (void)categories;
    if (in == NULL) return fmi2Error;
    in->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *in;
    Instance probe;
    (void)fmuResourceLocation; (void)visible;
    if (functions == NULL) return NULL;
    memset(&probe, 0, sizeof probe);
    probe.cb = *functions;
    probe.name = (char *)(instanceName ? instanceName : "?");
    if (fmuType != fmi2CoSimulation) {
        say(&probe, fmi2Error, "logStatusError", "this FMU is for co-simulation only (it has no model exchange interface)");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, BR_GUID) != 0) {
        say(&probe, fmi2Error, "logStatusError", "the GUID %s is not this FMU's (%s): modelDescription.xml and the "
            "binary are from different exports", fmuGUID ? fmuGUID : "(none)", BR_GUID);
        return NULL;
    }
    in = (Instance *)(functions->allocateMemory ? functions->allocateMemory(1, sizeof(Instance))
                                                : calloc(1, sizeof(Instance)));
    if (in == NULL) return NULL;
    memset(in, 0, sizeof *in);
    in->cb = *functions;
    in->logging = loggingOn ? 1 : 0;
    {
        size_t n = strlen(probe.name) + 1;
        in->name = (char *)(functions->allocateMemory ? functions->allocateMemory(n, 1) : calloc(n, 1));
        if (in->name) memcpy(in->name, probe.name, n);
    }
    default_parameters(in);
    initial_state(in);
    in->mode = MODE_INSTANTIATED;
    say(in, fmi2OK, "logEvents", "instantiated %s (%s), fixed step dt = %.17g s", BR_MODEL_NAME, BR_GUID, BR_DT);
    return in;
}

static void release(Instance *in, void *p) {
    if (p == NULL) return;
    if (in->cb.freeMemory) in->cb.freeMemory(p); else free(p);
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (in == NULL) return;
    release(in, in->name);
    in->name = NULL;
    release(in, in);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *in = (Instance *)c;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (in == NULL) return fmi2Error;
    if (in->mode != MODE_INSTANTIATED) return refuse(in, "%s: fmi2SetupExperiment is allowed only after fmi2Instantiate", "state");
    if (startTime != 0.0) {
        say(in, fmi2Error, "logStatusError", "start time %.15g s: a blockrun diagram starts at t = 0 "
            "(its sources and initial states are those of t = 0)", startTime);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    if (in->mode != MODE_INSTANTIATED) return refuse(in, "%s: fmi2EnterInitializationMode is allowed only after fmi2Instantiate", "state");
    in->mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    if (in->mode != MODE_INITIALIZATION) return refuse(in, "%s: fmi2ExitInitializationMode is allowed only in initialization mode", "state");
    in->mode = MODE_STEP;
    say(in, fmi2OK, "logEvents", "initialized at t = 0");
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    in->mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    default_parameters(in);
    initial_state(in);
    in->mode = MODE_INSTANTIATED;
    say(in, fmi2OK, "logEvents", "reset to t = 0");
    return fmi2OK;
}

/* -- values ----------------------------------------------------------------------------------- */

static int lookup(Instance *in, fmi2ValueReference vr, int type) {
    if (vr < 1 || vr > BR_NVARS) {
        say(in, fmi2Error, "logStatusError", "value reference %u is not a variable of this FMU (1 .. %d)",
            (unsigned)vr, BR_NVARS);
        return -1;
    }
    if (br_vars[vr - 1].type != type) {
        say(in, fmi2Error, "logStatusError", "'%s' is a %s variable, not %s", br_vars[vr - 1].name,
            type_names[br_vars[vr - 1].type], type_names[type]);
        return -1;
    }
    return (int)vr - 1;
}

static fmi2Status get_values(Instance *in, const fmi2ValueReference vr[], size_t nvr, int type, double out[]) {
    size_t i;
    if (in == NULL) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        int v = lookup(in, vr[i], type);
        if (v < 0) return fmi2Error;
        switch (br_vars[v].kind) {
        case KIND_HOST: out[i] = in->s.HOST[br_vars[v].index]; break;
        case KIND_SIGNAL: out[i] = signals(in)[br_vars[v].index]; break;
        default: out[i] = parameter_value(in, br_vars[v].index); break;
        }
    }
    return fmi2OK;
}

static fmi2Status set_values(Instance *in, const fmi2ValueReference vr[], size_t nvr, int type, const double value[]) {
    size_t i;
    if (in == NULL) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        int v = lookup(in, vr[i], type);
        if (v < 0) return fmi2Error;
        switch (br_vars[v].kind) {
        case KIND_HOST:
            if (in->mode == MODE_TERMINATED || in->mode == MODE_ERROR)
                return refuse(in, "input '%s' set after the FMU terminated or failed", br_vars[v].name);
            in->s.HOST[br_vars[v].index] = value[i];
            in->observed = 0;
            break;
        case KIND_PARAM:
            if (in->mode != MODE_INSTANTIATED && in->mode != MODE_INITIALIZATION)
                return refuse(in, "parameter '%s' can be set only before fmi2ExitInitializationMode", br_vars[v].name);
            if (set_parameter(in, br_vars[v].index, br_vars[v].name, value[i]) != fmi2OK) return fmi2Error;
            break;
        default:
            return refuse(in, "'%s' is an output: it cannot be set", br_vars[v].name);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return get_values((Instance *)c, vr, nvr, TYPE_REAL, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return set_values((Instance *)c, vr, nvr, TYPE_REAL, value);
}

/* fmi2Get/SetInteger and fmi2Get/SetBoolean: the values pass through doubles, 64 at a time */
#define INTEGER_OF(v) ((fmi2Integer)(v))
#define BOOLEAN_OF(v) ((v) != 0.0 ? fmi2True : fmi2False)
#define DOUBLE_OF_INTEGER(v) ((double)(v))
#define DOUBLE_OF_BOOLEAN(v) ((v) ? 1.0 : 0.0)
#define GET_AND_SET(NAME, ID)                                                                                 \
fmi2Status fmi2Get##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2##NAME value[]) { \
    double buf[64];                                                                                        \
    size_t done, j, m;                                                                                     \
    for (done = 0; done < nvr; done += m) {                                                                \
        m = nvr - done > 64 ? 64 : nvr - done;                                                             \
        if (get_values((Instance *)c, vr + done, m, TYPE_##ID, buf) != fmi2OK) return fmi2Error;           \
        for (j = 0; j < m; j++) value[done + j] = ID##_OF(buf[j]);                                         \
    }                                                                                                      \
    return fmi2OK;                                                                                         \
}                                                                                                          \
fmi2Status fmi2Set##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,                       \
                         const fmi2##NAME value[]) {                                                       \
    double buf[64];                                                                                        \
    size_t done, j, m;                                                                                     \
    for (done = 0; done < nvr; done += m) {                                                                \
        m = nvr - done > 64 ? 64 : nvr - done;                                                             \
        for (j = 0; j < m; j++) buf[j] = DOUBLE_OF_##ID(value[done + j]);                                  \
        if (set_values((Instance *)c, vr + done, m, TYPE_##ID, buf) != fmi2OK) return fmi2Error;           \
    }                                                                                                      \
    return fmi2OK;                                                                                         \
}
GET_AND_SET(Integer, INTEGER)
GET_AND_SET(Boolean, BOOLEAN)

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    if (nvr == 0) return fmi2OK;
    return refuse((Instance *)c, "%s: this FMU has no String variables", "fmi2GetString");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    if (nvr == 0) return fmi2OK;
    return refuse((Instance *)c, "%s: this FMU has no String variables", "fmi2SetString");
}

/* -- FMU state --------------------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *in = (Instance *)c;
    Snapshot *snap;
    if (in == NULL || FMUstate == NULL) return fmi2Error;
    snap = (Snapshot *)*FMUstate;
    if (snap == NULL) {
        snap = (Snapshot *)(in->cb.allocateMemory ? in->cb.allocateMemory(1, sizeof(Snapshot))
                                                  : calloc(1, sizeof(Snapshot)));
        if (snap == NULL) return refuse(in, "%s: out of memory", "fmi2GetFMUstate");
    }
    *snap = in->s;
    *FMUstate = snap;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *in = (Instance *)c;
    if (in == NULL || FMUstate == NULL) return fmi2Error;
    in->s = *(Snapshot *)FMUstate;
    in->observed = 0;
    if (in->mode == MODE_ERROR) in->mode = MODE_STEP;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *in = (Instance *)c;
    if (in == NULL || FMUstate == NULL) return fmi2Error;
    release(in, *FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate; (void)size;
    return refuse((Instance *)c, "%s: this FMU does not serialize its state (canSerializeFMUstate is false)",
                  "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    (void)FMUstate; (void)serializedState; (void)size;
    return refuse((Instance *)c, "%s: this FMU does not serialize its state (canSerializeFMUstate is false)",
                  "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    (void)serializedState; (void)size; (void)FMUstate;
    return refuse((Instance *)c, "%s: this FMU does not serialize its state (canSerializeFMUstate is false)",
                  "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return refuse((Instance *)c, "%s: this FMU gives no directional derivatives", "fmi2GetDirectionalDerivative");
}

/* -- co-simulation -------------------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return refuse((Instance *)c, "%s: this FMU does not interpolate inputs (canInterpolateInputs is false)",
                  "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return refuse((Instance *)c, "%s: this FMU gives no output derivatives (maxOutputDerivativeOrder is 0)",
                  "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *in = (Instance *)c;
    double now, steps;
    int64_t n, i;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (in == NULL) return fmi2Error;
    if (in->mode != MODE_STEP)
        return refuse(in, "%s: fmi2DoStep is allowed only after fmi2ExitInitializationMode (and not after an error)",
                      "state");
    now = (double)in->s.k * BR_DT;
    if (fabs(currentCommunicationPoint - now) > 1e-9 * fmax(BR_DT, fabs(now))) {
        say(in, fmi2Error, "logStatusError", "communication point %.15g s is not the FMU's time %.15g s "
            "(step %lld of dt = %.15g s)", currentCommunicationPoint, now, (long long)in->s.k, BR_DT);
        return fmi2Error;
    }
    steps = communicationStepSize / BR_DT;
    n = (int64_t)llround(steps);
    if (!(communicationStepSize > 0.0) || n < 1 || fabs(steps - (double)n) > 1e-9 * fmax(1.0, (double)n)) {
        say(in, fmi2Error, "logStatusError", "communication step %.15g s is not a multiple of the FMU's fixed "
            "step dt = %.15g s (simulation.dt of the diagram): use a step of n * %.15g s", communicationStepSize,
            BR_DT, BR_DT);
        return fmi2Error;
    }
    br_run_chunk(in->s.k, in->s.k + n, BR_DT, in->s.X, in->s.XD, in->s.H, in->s.HOST, in->P, in->S, 0, 0);
    in->s.k += n;
    in->observed = 0;
    for (i = 0; i < BR_NX; i++) {
        if (!isfinite(in->s.X[i])) {
            in->mode = MODE_ERROR;
            say(in, fmi2Error, "logStatusError", "the continuous state became NaN or Inf by t = %.15g s "
                "(state element %lld); run the diagram with blockrun to find the block and port",
                (double)in->s.k * BR_DT, (long long)i);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return refuse((Instance *)c, "%s: fmi2DoStep is synchronous; there is no step to cancel", "fmi2CancelStep");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return refuse((Instance *)c, "%s: fmi2DoStep is synchronous; it has no pending status", "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) { *value = (double)in->s.k * BR_DT; return fmi2OK; }
    return refuse(in, "%s: only fmi2LastSuccessfulTime is a real status", "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return refuse((Instance *)c, "%s: there is no integer status", "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    if (s == fmi2Terminated) { *value = fmi2False; return fmi2OK; }
    return refuse(in, "%s: only fmi2Terminated is a boolean status", "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return refuse((Instance *)c, "%s: there is no string status", "fmi2GetStringStatus");
}
