/*
 * FMI 2.0 co-simulation export layer for FMUs written in Python.
 *
 * The FMU's slave is a Python class with the pythonfmu.Fmi2Slave interface (do_step,
 * get_real, set_real, ..., enter_initialization_mode, _get_fmu_state, ... and the list
 * log_queue of messages). This library implements the FMI 2.0 C functions (written from
 * the FMI 2.0 standard against its headers) and calls that class. get_real and set_real
 * receive the value references as a tuple of ints, the same tuple object while the host
 * passes the same references as in the previous call of that function (the other
 * get_XXX/set_XXX receive lists).
 *
 * The interpreter
 *   In a Python host (fmpy, libcosimpy, ecospy, Dask workers) the process' interpreter is
 *   used; every call holds the GIL through PyGILState_Ensure/Release only while it is in
 *   Python. In a non-Python host the library loads libpython and initialises Python
 *   itself (without signal handlers) from the locations recorded in
 *   resources/fmi2_python.cfg when the FMU was built. Overrides, in this order:
 *     - a libpython already in the process (the host's, or LD_PRELOAD) is always used;
 *       AUV_COSIM_LIBPYTHON names another library to load instead of the recorded one;
 *     - PYTHONHOME, if set, replaces the recorded Python home;
 *     - PYTHONPATH entries come before the recorded site-packages folders.
 *   No Python C API symbol is linked: all are looked up at run time (dlsym), so the
 *   library loads in any host, and only the stable ABI (Py_LIMITED_API) is used, so one
 *   build serves every Python 3.8+. The interpreter is never finalised: nothing runs
 *   at unload or at process exit.
 *
 * Direct values
 *   A slave may declare that its inputs and its outputs are each a contiguous run of Real
 *   value references: the attribute fmi_io = (first input, number of inputs, first output,
 *   number of outputs), with the method fmi_step(current_time, step_size, inputs), which
 *   does what set_real of the whole input run (inputs a list of floats, or None: the inputs
 *   as they are) followed by do_step does, and returns the outputs as a list of floats (or
 *   False where do_step returns False). In Step Mode the library then keeps C copies of
 *   the inputs and outputs: fmi2SetReal of inputs and fmi2GetReal of outputs (or of inputs)
 *   are served from them without entering Python, and fmi2DoStep makes one Python call.
 *   The copies are exact (doubles in, doubles out), so the slave sees the same values as
 *   through set_real and get_real. Before any other call enters Python, inputs set since
 *   the last step are given to the slave with set_real, and the copies are forgotten
 *   afterwards (that call may change the values: fmi2SetFMUstate, fmi2Reset, ...), so
 *   every other call sees the slave as it would without the copies. A slave without
 *   fmi_io is called for every value call. A slave with fmi_io may also have fmi_hook: after
 *   a step through fmi_step, it may arm the library to take the next steps of that size
 *   itself, up to the slave's step hook ("Steps without fmi_step" below).
 *
 * Errors
 *   Illegal calls for the instance's state (the FMI 2.0 co-simulation state machine) and
 *   invalid arguments are refused with fmi2Error and a logged message; the instance is
 *   left as it was. A ValueError raised by the slave is such a refusal (the slave checks
 *   its arguments before it changes anything). Any other Python exception is a failure:
 *   fmi2Error, the message with its traceback, and the instance enters the error state,
 *   from which fmi2GetXXX, fmi2SetFMUstate, fmi2Reset, fmi2Terminate and fmi2FreeInstance
 *   are still accepted. do_step returning False is fmi2Discard (step failed). A
 *   KeyboardInterrupt (SIGINT in a Python host) during a call is such a failure, and
 *   the interrupt is raised again for the host (PyErr_SetInterrupt), so that the host
 *   sees its KeyboardInterrupt right after the call returns.
 *   Instances and FMU states are checked against registries before use: a pointer that
 *   is not a live instance of this library (freed already, never created) is refused
 *   with a message on stderr, never dereferenced.
 */
#define _GNU_SOURCE
#define Py_LIMITED_API 0x03080000
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <wchar.h>

#include "fmi2Functions.h"

#define CONFIG_FILE "fmi2_python.cfg"
#define MODULE_FILE "slavemodule.txt"
#define MAX_SITE_DIRS 8
#define MAX_LINE 4096
#define MESSAGE_SIZE 8192
#define QUARANTINE 64          /* freed instances whose memory is kept (double-free check) */
#define STATE_MAGIC "PyFMI2S\001"
#define STATE_MAGIC_SIZE 8
#define INSTANCE_MAGIC 0x46574d49u  /* a live instance */
#define DEAD_MAGIC 0x44454144u      /* a freed instance in quarantine */

/* ------------------------------------------------------------------ Python API table */

#define PY_FUNCTIONS(X) \
    X(Py_IsInitialized) X(Py_InitializeEx) X(PyEval_SaveThread) X(PyGILState_Ensure) \
    X(PyGILState_Release) X(Py_DecodeLocale) X(Py_GetVersion) X(Py_IncRef) X(Py_DecRef) \
    X(Py_CompileString) X(PyEval_EvalCode) X(PyImport_ImportModule) X(PyDict_New) \
    X(PyDict_SetItemString) X(PyDict_GetItemString) X(PyObject_GetAttrString) \
    X(PyObject_GetAttr) X(PyObject_CallObject) X(PyObject_IsTrue) X(PyObject_Str) \
    X(PyUnicode_InternFromString) X(PyUnicode_FromString) X(PyUnicode_DecodeUTF8) \
    X(PyUnicode_AsUTF8String) X(PyBytes_AsString) X(PyBytes_Size) X(PyBytes_FromStringAndSize) \
    X(PyTuple_New) X(PyTuple_SetItem) X(PyList_New) X(PyList_SetItem) X(PyList_SetSlice) \
    X(PySequence_Size) X(PySequence_GetItem) X(PyLong_FromUnsignedLong) X(PyLong_FromLong) \
    X(PyLong_AsLong) X(PyFloat_FromDouble) X(PyFloat_AsDouble) X(PyBool_FromLong) \
    X(PyErr_Occurred) X(PyErr_Fetch) X(PyErr_NormalizeException) X(PyErr_GivenExceptionMatches) \
    X(PyErr_Clear) X(PyErr_SetInterrupt) X(PyType_GetFlags) X(PyList_GetItem) X(PyErr_Restore) \
    X(PyCallable_Check)

#define PY_DATA(X) X(_Py_NoneStruct) X(PyExc_ValueError) X(PyExc_KeyboardInterrupt) X(PyExc_Exception) \
    X(PyFloat_Type)

static struct {
#define DECLARE(name) __typeof__(name) *name;
    PY_FUNCTIONS(DECLARE)
    PY_DATA(DECLARE)
#undef DECLARE
    void (*SetPythonHome)(const wchar_t *);   /* deprecated since 3.11: optional */
    int (*IsFinalizing)(void);                /* Py_IsFinalizing or _Py_IsFinalizing */
} P;

static pthread_mutex_t python_lock = PTHREAD_MUTEX_INITIALIZER;
static int python_ready = 0;          /* the table is filled and Python initialised */
static PyObject *bootstrap = NULL;    /* namespace of the helper functions below */
static PyObject *name_do_step, *name_get_real, *name_set_real, *name_log_queue, *name_fmi_step, *name_fmi_io,
    *name_fmi_hook, *name_fmi_outputs, *name_fmi_step_failed;
static wchar_t *python_home = NULL;   /* given to Py_SetPythonHome: must live as long as Python */

#define PY_NONE ((PyObject *)P._Py_NoneStruct)

/* Helpers that are easier in Python; compiled once per process and library. */
static const char BOOTSTRAP[] =
    "import importlib, inspect, os, sys, traceback\n"
    "def add_site_dirs(dirs):\n"
    "    import site\n"
    "    before = list(sys.path)\n"
    "    for d in dirs:\n"
    "        if os.path.isdir(d) and d not in sys.path:\n"
    "            site.addsitedir(d)\n"
    "    added = [p for p in sys.path if p not in before]\n"
    "    env = [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]\n"
    "    n = 0\n"
    "    while n < len(before) and before[n] in env:\n"
    "        n += 1\n"
    "    sys.path[:] = before[:n] + added + before[n:]\n"
    "def create(module_name, resources, instance_name, visible):\n"
    "    if resources not in sys.path:\n"
    "        sys.path.insert(0, resources)\n"
    "    module = importlib.import_module(module_name)\n"
    "    found = [v for v in vars(module).values() if isinstance(v, type) and not inspect.isabstract(v)\n"
    "             and any(b.__name__ == 'Fmi2Slave' for b in v.__mro__[1:])]\n"
    "    if not found:\n"
    "        raise TypeError(f'module {module_name!r} defines no Fmi2Slave class')\n"
    "    depth = max(len(c.__mro__) for c in found)\n"
    "    best = [c for c in found if len(c.__mro__) == depth]\n"
    "    if len(best) > 1:\n"
    "        raise TypeError(f'module {module_name!r} defines several Fmi2Slave classes: {best}')\n"
    "    return best[0](instance_name=instance_name, resources=resources, visible=bool(visible))\n"
    "def describe(kind, value, tb, full):\n"
    "    if full:\n"
    "        return ''.join(traceback.format_exception(kind, value, tb)).rstrip()\n"
    "    return str(value) or kind.__name__\n"
    "def categories(slave):\n"
    "    return list(getattr(slave, 'log_categories', {}) or {})\n";

/* ------------------------------------------------------------------ small utilities */

static char library_name[256] = "fmi2_python";

static void note_library_name(void) {
    Dl_info info;
    if (dladdr((void *)&note_library_name, &info) && info.dli_fname) {
        const char *slash = strrchr(info.dli_fname, '/');
        snprintf(library_name, sizeof library_name, "%s", slash ? slash + 1 : info.dli_fname);
    }
}

/* A message that no instance logger can take (no instance, or an invalid pointer). */
static void report_stderr(const char *format, ...) {
    char text[MESSAGE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    fprintf(stderr, "%s: %s\n", library_name, text);
    fflush(stderr);
}

static char *copy_string(const char *s) {
    size_t n = strlen(s) + 1;
    char *out = malloc(n);
    if (out) memcpy(out, s, n);
    return out;
}

static int is_directory(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

static int is_regular_file(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

static int hex_value(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The local path of a resource location: file:///p, file:/p, file://localhost/p (RFC 8089,
 * percent-decoded), or a plain absolute path. Returns 0 and a message if it is none of these. */
static int resource_path(const char *uri, char *path, size_t size, char *why, size_t why_size) {
    const char *p;
    size_t n = 0;
    if (uri == NULL || uri[0] == '\0') {
        snprintf(why, why_size, "no resource location given (%s)", uri == NULL ? "NULL" : "empty string");
        return 0;
    }
    if (strncmp(uri, "file:", 5) == 0) {
        p = uri + 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            if (strncmp(p, "localhost/", 10) == 0) p += 9;
            else if (*p != '/') {
                snprintf(why, why_size, "resource location '%s' names another host (only local files)", uri);
                return 0;
            }
        }
        if (*p != '/') {
            snprintf(why, why_size, "resource location '%s' is not an absolute file URI", uri);
            return 0;
        }
    } else if (uri[0] == '/') {
        p = uri;
    } else {
        snprintf(why, why_size, "resource location '%s' is not a file URI (file:///path)", uri);
        return 0;
    }
    for (; *p; ++p) {
        char c = *p;
        if (c == '%') {
            int hi = hex_value(p[1]), lo = hi < 0 ? -1 : hex_value(p[2]);
            if (hi < 0 || lo < 0 || (hi == 0 && lo == 0)) {
                snprintf(why, why_size, "resource location '%s' has an invalid percent escape", uri);
                return 0;
            }
            c = (char)(hi * 16 + lo);
            p += 2;
        }
        if (n + 1 >= size) {
            snprintf(why, why_size, "resource location '%s' is too long", uri);
            return 0;
        }
        path[n++] = c;
    }
    while (n > 1 && path[n - 1] == '/') --n;
    path[n] = '\0';
    return 1;
}

/* ------------------------------------------------------------------ configuration */

typedef struct {
    char guid[128];
    char libpython[MAX_LINE];
    char home[MAX_LINE];
    char stdlib[MAX_LINE];
    char site[MAX_SITE_DIRS][MAX_LINE];
    int n_site;
    char module[256];
} Config;

static void strip(char *s) {
    size_t n = strlen(s);
    while (n > 0 && (s[n - 1] == '\n' || s[n - 1] == '\r' || s[n - 1] == ' ')) s[--n] = '\0';
}

/* Reads resources/fmi2_python.cfg (key=value lines) and resources/slavemodule.txt. */
static int read_config(const char *resources, Config *cfg, char *why, size_t why_size) {
    char path[PATH_MAX + 64], line[MAX_LINE + 64];
    FILE *f;
    memset(cfg, 0, sizeof *cfg);
    snprintf(path, sizeof path, "%s/%s", resources, CONFIG_FILE);
    if (!is_regular_file(path) || (f = fopen(path, "r")) == NULL) {
        snprintf(why, why_size, "%s is missing: not the resources folder of this FMU", path);
        return 0;
    }
    while (fgets(line, sizeof line, f)) {
        char *eq = strchr(line, '=');
        strip(line);
        if (!eq || line[0] == '#') continue;
        *eq = '\0';
        const char *value = eq + 1;
        if (strcmp(line, "guid") == 0) snprintf(cfg->guid, sizeof cfg->guid, "%s", value);
        else if (strcmp(line, "libpython") == 0) snprintf(cfg->libpython, sizeof cfg->libpython, "%s", value);
        else if (strcmp(line, "home") == 0) snprintf(cfg->home, sizeof cfg->home, "%s", value);
        else if (strcmp(line, "stdlib") == 0) snprintf(cfg->stdlib, sizeof cfg->stdlib, "%s", value);
        else if (strcmp(line, "site") == 0 && cfg->n_site < MAX_SITE_DIRS)
            snprintf(cfg->site[cfg->n_site++], MAX_LINE, "%s", value);
    }
    fclose(f);
    snprintf(path, sizeof path, "%s/%s", resources, MODULE_FILE);
    if (!is_regular_file(path) || (f = fopen(path, "r")) == NULL) {
        snprintf(why, why_size, "%s is missing", path);
        return 0;
    }
    if (!fgets(line, sizeof line, f)) line[0] = '\0';
    fclose(f);
    strip(line);
    snprintf(cfg->module, sizeof cfg->module, "%s", line);
    if (cfg->module[0] == '\0' || cfg->guid[0] == '\0') {
        snprintf(why, why_size, "%s/%s or %s names no slave module or GUID", resources, MODULE_FILE, CONFIG_FILE);
        return 0;
    }
    return 1;
}

/* ------------------------------------------------------------------ loading Python */

static int resolve_symbols(void *handle, char *why, size_t why_size) {
#define RESOLVE(name) \
    if ((*(void **)&P.name = dlsym(handle, #name)) == NULL) { \
        snprintf(why, why_size, "the Python library has no symbol %s", #name); return 0; }
    PY_FUNCTIONS(RESOLVE)
    PY_DATA(RESOLVE)
#undef RESOLVE
    *(void **)&P.SetPythonHome = dlsym(handle, "Py_SetPythonHome");
    *(void **)&P.IsFinalizing = dlsym(handle, "Py_IsFinalizing");
    if (!P.IsFinalizing) *(void **)&P.IsFinalizing = dlsym(handle, "_Py_IsFinalizing");
    return 1;
}

static int python_alive(void) {
    return python_ready && P.Py_IsInitialized() && !(P.IsFinalizing && P.IsFinalizing());
}

/* The standard library of the home about to be used must exist: Py_InitializeEx aborts the
 * process when it cannot find it, so it is checked first. */
static int check_home(const char *home, const char *stdlib, char *why, size_t why_size) {
    char probe[PATH_MAX + 64], version[16];
    const char *v = P.Py_GetVersion();
    size_t n = strcspn(v, " ");
    int dots = 0;
    size_t k;
    for (k = 0; k < n && k < sizeof version - 1; ++k) {
        if (v[k] == '.' && ++dots == 2) break;
        version[k] = v[k];
    }
    version[k] = '\0';
    if (home && home[0]) snprintf(probe, sizeof probe, "%s/lib/python%s/encodings/__init__.py", home, version);
    else if (stdlib && stdlib[0]) snprintf(probe, sizeof probe, "%s/encodings/__init__.py", stdlib);
    else return 1;  /* nothing recorded: Python finds its home itself */
    if (!is_regular_file(probe)) {
        snprintf(why, why_size, "the Python %s standard library is not at %s (set PYTHONHOME to the folder "
                 "of a Python %s installation)", version, probe, version);
        return 0;
    }
    return 1;
}

static PyObject *bootstrap_function(const char *name) {
    return P.PyDict_GetItemString(bootstrap, name);  /* borrowed */
}

static void describe_pending_error(char *out, size_t size, int full);

/* Fills the table and, in a non-Python host, initialises Python. Once per library load. */
static int ensure_python(const Config *cfg, char *why, size_t why_size) {
    int ok = 0, initialised_here = 0;
    pthread_mutex_lock(&python_lock);
    if (python_ready) {
        pthread_mutex_unlock(&python_lock);
        return 1;
    }
    void *handle = RTLD_DEFAULT;
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") == NULL) {
        const char *lib = getenv("AUV_COSIM_LIBPYTHON");
        if (!lib || !lib[0]) lib = cfg->libpython;
        handle = lib[0] ? dlopen(lib, RTLD_NOW | RTLD_GLOBAL) : NULL;
        if (handle == NULL) {
            const char *base = strrchr(lib, '/');
            if (base && (handle = dlopen(base + 1, RTLD_NOW | RTLD_GLOBAL)) == NULL) base = NULL;
            if (handle == NULL) {
                snprintf(why, why_size, "cannot load the Python library '%s': %s (set AUV_COSIM_LIBPYTHON to "
                         "a libpython3.so of a Python with numpy)", lib, dlerror());
                goto done;
            }
        }
    }
    if (!resolve_symbols(handle, why, why_size)) goto done;
    if (!P.Py_IsInitialized()) {
        const char *env_home = getenv("PYTHONHOME");
        int use_recorded = !(env_home && env_home[0]);
        if (!check_home(use_recorded ? cfg->home : env_home, use_recorded ? cfg->stdlib : NULL, why, why_size))
            goto done;
        if (use_recorded && cfg->home[0]) {
            python_home = P.Py_DecodeLocale(cfg->home, NULL);
            if (python_home && P.SetPythonHome) P.SetPythonHome(python_home);
            else setenv("PYTHONHOME", cfg->home, 1);
        }
        P.Py_InitializeEx(0);  /* 0: no signal handlers, the host keeps its own */
        initialised_here = 1;
    }
    {
        PyGILState_STATE gil = P.PyGILState_Ensure();
        PyObject *code = P.Py_CompileString(BOOTSTRAP, "<fmi2_python>", Py_file_input);
        PyObject *ns = P.PyDict_New(), *builtins = P.PyImport_ImportModule("builtins"), *result = NULL;
        if (code && ns && builtins && P.PyDict_SetItemString(ns, "__builtins__", builtins) == 0)
            result = P.PyEval_EvalCode(code, ns, ns);
        if (result) {
            bootstrap = ns;
            ns = NULL;
            name_do_step = P.PyUnicode_InternFromString("do_step");
            name_get_real = P.PyUnicode_InternFromString("get_real");
            name_set_real = P.PyUnicode_InternFromString("set_real");
            name_log_queue = P.PyUnicode_InternFromString("log_queue");
            name_fmi_step = P.PyUnicode_InternFromString("fmi_step");
            name_fmi_io = P.PyUnicode_InternFromString("fmi_io");
            name_fmi_hook = P.PyUnicode_InternFromString("fmi_hook");
            name_fmi_outputs = P.PyUnicode_InternFromString("fmi_outputs");
            name_fmi_step_failed = P.PyUnicode_InternFromString("fmi_step_failed");
            ok = name_do_step && name_get_real && name_set_real && name_log_queue && name_fmi_step && name_fmi_io
                 && name_fmi_hook && name_fmi_outputs && name_fmi_step_failed;
        }
        if (ok && initialised_here && cfg->n_site > 0) {
            PyObject *dirs = P.PyList_New(cfg->n_site), *args = P.PyTuple_New(1), *r = NULL;
            for (int i = 0; dirs && i < cfg->n_site; ++i) P.PyList_SetItem(dirs, i, P.PyUnicode_FromString(cfg->site[i]));
            if (dirs && args && P.PyTuple_SetItem(args, 0, dirs) == 0) {
                dirs = NULL;
                r = P.PyObject_CallObject(bootstrap_function("add_site_dirs"), args);
            }
            ok = r != NULL;
            if (r) P.Py_DecRef(r);
            if (dirs) P.Py_DecRef(dirs);
            if (args) P.Py_DecRef(args);
        }
        if (!ok) {
            char text[MESSAGE_SIZE] = "";
            if (P.PyErr_Occurred()) describe_pending_error(text, sizeof text, 1);
            snprintf(why, why_size, "the FMI layer's Python helpers failed: %s", text);
        }
        if (code) P.Py_DecRef(code);
        if (ns) P.Py_DecRef(ns);
        if (builtins) P.Py_DecRef(builtins);
        if (result) P.Py_DecRef(result);
        P.PyGILState_Release(gil);
    }
    if (initialised_here) P.PyEval_SaveThread();  /* the GIL is taken per call from now on */
    python_ready = ok;
done:
    pthread_mutex_unlock(&python_lock);
    return ok;
}

/* ------------------------------------------------------------------ instances */

typedef enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INITIALIZATION = 1 << 1,
    ST_STEP_COMPLETE = 1 << 2,
    ST_STEP_FAILED = 1 << 3,
    ST_TERMINATED = 1 << 4,
    ST_ERROR = 1 << 5,
} FmuState;

#define ST_ANY (ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP_COMPLETE | ST_STEP_FAILED | ST_TERMINATED | ST_ERROR)
#define MASK_GET (ST_INITIALIZATION | ST_STEP_COMPLETE | ST_STEP_FAILED | ST_TERMINATED | ST_ERROR)
#define MASK_SET (ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP_COMPLETE)
/* fmi2Terminate after an error too, so that a host can clean up as it always does */
#define MASK_TERMINATE (ST_STEP_COMPLETE | ST_STEP_FAILED | ST_ERROR)
#define MASK_STATUS (ST_STEP_COMPLETE | ST_STEP_FAILED | ST_TERMINATED)

static const char *state_name(int s) {
    switch (s) {
    case ST_INSTANTIATED: return "Instantiated";
    case ST_INITIALIZATION: return "Initialization Mode";
    case ST_STEP_COMPLETE: return "Step Mode";
    case ST_STEP_FAILED: return "Step Failed (after a discarded step)";
    case ST_TERMINATED: return "Terminated";
    case ST_ERROR: return "Error (after an earlier error)";
    }
    return "unknown";
}

typedef struct Message {
    fmi2Status status;
    char *category;
    char *text;
} Message;

typedef struct StateCopy StateCopy;

/* The value references of the last fmi2GetReal or fmi2SetReal call and the Python tuple made
 * of them: while the host passes the same references, the slave gets the same tuple again
 * (immutable, so the slave may remember what it checked by the tuple's identity) and no
 * Python object is made for them. */
typedef struct {
    fmi2ValueReference *vr;           /* a copy of the references (NULL: empty) */
    size_t nvr;
    PyObject *tuple;                  /* a reference owned here */
} VrCache;

enum { CACHE_GET_REAL, CACHE_SET_REAL, CACHE_INPUTS, N_VR_CACHES };

/* The methods of every step, looked up once per slave object (see call_slave). */
enum { BOUND_DO_STEP, BOUND_GET_REAL, BOUND_SET_REAL, BOUND_FMI_STEP, N_BOUND };

/* The C copies of a slave's inputs and outputs (see "Direct values" above). */
typedef struct {
    int enabled;                      /* the slave declares fmi_io and fmi_step */
    fmi2ValueReference in0, out0;     /* the first input and output value references */
    size_t n_in, n_out;
    double *in, *out;                 /* the copies (NULL where the run is empty) */
    fmi2ValueReference *in_vr;        /* in0, in0 + 1, ...: the input run's references */
    int in_known;                     /* in[] holds the slave's inputs */
    int in_dirty;                     /* in[] holds inputs the slave has not been given */
    int out_known;                    /* out[] holds the slave's outputs */
    int hookable;                     /* the slave has fmi_hook (see "Steps without fmi_step") */
    PyObject *hook, *real, *nominal;  /* armed: fmi_hook's step hook, Real values list, h (owned; else NULL) */
    double step_size, h, tolerance;   /* armed: the step size, the nominal step, the grid tolerance (s) */
    int declined;                     /* fmi_hook returned None since the slave last entered Python otherwise */
} Direct;

typedef struct Instance {
    unsigned magic;
    struct Instance *next;            /* registry */
    char *name;
    char *resources;
    char *module;
    fmi2Boolean visible;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int debug_logging;
    char **categories;                /* enabled debug categories (NULL: all) */
    size_t n_categories;
    int state;
    double last_successful_time;
    PyObject *slave;
    char **strings;                   /* results of the last fmi2GetString */
    size_t n_strings;
    Message *pending;                 /* messages to give the logger once the GIL is released */
    size_t n_pending, cap_pending;
    StateCopy *states;                /* FMU states of this instance */
    int interrupted;                  /* a KeyboardInterrupt to raise again for the host */
    VrCache vr_cache[N_VR_CACHES];    /* the last references of fmi2GetReal, fmi2SetReal; the inputs */
    PyObject *bound[N_BOUND];         /* the slave's do_step, get_real, set_real, fmi_step (owned; NULL: not yet) */
    Direct direct;                    /* the C copies of the inputs and outputs */
} Instance;

struct StateCopy {
    char magic[STATE_MAGIC_SIZE];
    StateCopy *next;
    Instance *owner;
    int fmu_state;
    PyObject *value;
};

static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;
static Instance *registry = NULL;
static Instance *quarantine[QUARANTINE];
static size_t quarantine_next = 0;

static void add_instance(Instance *c) {
    pthread_mutex_lock(&registry_lock);
    c->next = registry;
    registry = c;
    pthread_mutex_unlock(&registry_lock);
}

static int remove_instance(Instance *c) {
    int found = 0;
    pthread_mutex_lock(&registry_lock);
    for (Instance **p = &registry; *p; p = &(*p)->next) {
        if (*p == c) {
            *p = c->next;
            found = 1;
            break;
        }
    }
    pthread_mutex_unlock(&registry_lock);
    return found;
}

static int is_freed(const void *c) {
    for (size_t i = 0; i < QUARANTINE; ++i)
        if (quarantine[i] == c) return 1;
    return 0;
}

/* The instance behind a pointer from the host, or NULL (reported on stderr). */
static Instance *live_instance(fmi2Component c, const char *call) {
    Instance *found = NULL;
    int freed;
    pthread_mutex_lock(&registry_lock);
    for (Instance *p = registry; p; p = p->next)
        if (p == (Instance *)c) {
            found = p;
            break;
        }
    freed = !found && c && is_freed(c);
    pthread_mutex_unlock(&registry_lock);
    if (!found) {
        if (c == NULL) report_stderr("%s: the instance is NULL", call);
        else if (freed) report_stderr("%s: instance %p was freed already (fmi2FreeInstance)", call, c);
        else report_stderr("%s: %p is not an instance of this FMU", call, c);
    }
    return found;
}

/* Free the memory of an instance later: a second fmi2FreeInstance or a call after it is then
 * recognised as long as the address is kept here. */
static void bury(Instance *c) {
    Instance *old;
    c->magic = DEAD_MAGIC;
    pthread_mutex_lock(&registry_lock);
    old = quarantine[quarantine_next];
    quarantine[quarantine_next] = c;
    quarantine_next = (quarantine_next + 1) % QUARANTINE;
    pthread_mutex_unlock(&registry_lock);
    free(old);
}

/* At unload, only the C memory of freed instances goes; Python is left as it is (its
 * interpreter outlives this library, which is what keeps hosts from crashing at exit). */
__attribute__((destructor)) static void release_quarantine(void) {
    pthread_mutex_lock(&registry_lock);
    for (size_t i = 0; i < QUARANTINE; ++i) {
        free(quarantine[i]);
        quarantine[i] = NULL;
    }
    pthread_mutex_unlock(&registry_lock);
}

/* ------------------------------------------------------------------ logging */

static int category_enabled(const Instance *c, const char *category) {
    if (!c->debug_logging) return 0;
    if (c->categories == NULL) return 1;
    for (size_t i = 0; i < c->n_categories; ++i)
        if (strcmp(c->categories[i], category) == 0) return 1;
    return 0;
}

/* Queue a message; errors and warnings always, debug (ok) messages when enabled. */
static void queue_message(Instance *c, fmi2Status status, const char *category, const char *text) {
    if (status == fmi2OK && !category_enabled(c, category)) return;
    if (c->n_pending == c->cap_pending) {
        size_t cap = c->cap_pending ? 2 * c->cap_pending : 8;
        Message *grown = realloc(c->pending, cap * sizeof *grown);
        if (!grown) return;
        c->pending = grown;
        c->cap_pending = cap;
    }
    Message *m = &c->pending[c->n_pending];
    m->status = status;
    m->category = copy_string(category);
    m->text = copy_string(text);
    if (m->category && m->text) c->n_pending++;
    else {
        free(m->category);
        free(m->text);
    }
}

static void queue_format(Instance *c, fmi2Status status, const char *category, const char *format, ...) {
    char text[MESSAGE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    queue_message(c, status, category, text);
}

static const char *status_category(fmi2Status status) {
    switch (status) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

/* Give the queued messages to the host's logger (without the GIL). The logger formats its
 * message like printf, so '%' is doubled. */
static void flush_messages(Instance *c) {
    for (size_t i = 0; i < c->n_pending; ++i) {
        Message *m = &c->pending[i];
        if (c->logger) {
            size_t n = strlen(m->text), extra = 0;
            for (size_t k = 0; k < n; ++k) extra += m->text[k] == '%';
            char *escaped = extra ? malloc(n + extra + 1) : NULL;
            if (escaped) {
                size_t j = 0;
                for (size_t k = 0; k < n; ++k) {
                    escaped[j++] = m->text[k];
                    if (m->text[k] == '%') escaped[j++] = '%';
                }
                escaped[j] = '\0';
            }
            c->logger(c->env, c->name, m->status, m->category, escaped ? escaped : m->text);
            free(escaped);
        }
        free(m->category);
        free(m->text);
    }
    c->n_pending = 0;
}

/* A refusal by the layer itself: logged, nothing changed. */
static fmi2Status refuse(Instance *c, const char *format, ...) {
    char text[MESSAGE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    queue_format(c, fmi2Error, "logStatusError", "%s: %s", c->name, text);
    flush_messages(c);
    return fmi2Error;
}

static int allowed(Instance *c, int mask, const char *call) {
    if (c->state & mask) return 1;
    refuse(c, "%s is not allowed in state %s (FMI 2.0 co-simulation state machine)", call, state_name(c->state));
    return 0;
}

/* ------------------------------------------------------------------ calling Python */

static void describe_pending_error(char *out, size_t size, int full) {
    PyObject *type = NULL, *value = NULL, *tb = NULL, *text = NULL, *bytes = NULL;
    P.PyErr_Fetch(&type, &value, &tb);
    P.PyErr_NormalizeException(&type, &value, &tb);
    PyObject *describe = bootstrap ? bootstrap_function("describe") : NULL;
    if (describe && type) {
        PyObject *args = P.PyTuple_New(4);
        if (args) {
            P.Py_IncRef(type);
            P.PyTuple_SetItem(args, 0, type);
            P.Py_IncRef(value ? value : PY_NONE);
            P.PyTuple_SetItem(args, 1, value ? value : PY_NONE);
            P.Py_IncRef(tb ? tb : PY_NONE);
            P.PyTuple_SetItem(args, 2, tb ? tb : PY_NONE);
            P.PyTuple_SetItem(args, 3, P.PyBool_FromLong(full));
            text = P.PyObject_CallObject(describe, args);
            P.Py_DecRef(args);
        }
    }
    if (!text && value) {
        P.PyErr_Clear();
        text = P.PyObject_Str(value);
    }
    if (text) bytes = P.PyUnicode_AsUTF8String(text);
    snprintf(out, size, "%s", bytes ? P.PyBytes_AsString(bytes) : "(an exception that cannot be shown)");
    P.PyErr_Clear();
    if (bytes) P.Py_DecRef(bytes);
    if (text) P.Py_DecRef(text);
    if (type) P.Py_DecRef(type);
    if (value) P.Py_DecRef(value);
    if (tb) P.Py_DecRef(tb);
}

typedef enum { CALL_OK, CALL_REFUSED, CALL_FAILED } Outcome;

/* After a Python call that raised: classify, log, clear. A ValueError is a refusal; a
 * KeyboardInterrupt is given back to the host; anything else is a failure. */
/* The call being made, formatted only for a message (not on every call). */
typedef struct {
    const char *name;
    const fmi2ValueReference *vr;
    size_t nvr;
    int timed;
    double t, h;
} CallInfo;

static void describe_vrs(char *out, size_t size, const char *call, const fmi2ValueReference vr[], size_t nvr);

static const char *call_text(const CallInfo *ci, char *out, size_t size) {
    if (ci->vr) describe_vrs(out, size, ci->name, ci->vr, ci->nvr);
    else if (ci->timed) snprintf(out, size, "%s(t=%.17g, h=%.17g)", ci->name, ci->t, ci->h);
    else snprintf(out, size, "%s", ci->name);
    return out;
}

static Outcome python_error(Instance *c, const CallInfo *ci) {
    char call[512];
    call_text(ci, call, sizeof call);
    PyObject *type = P.PyErr_Occurred();
    int refusal = type && P.PyErr_GivenExceptionMatches(type, *P.PyExc_ValueError);
    int interrupt = type && P.PyErr_GivenExceptionMatches(type, *P.PyExc_KeyboardInterrupt);
    char text[MESSAGE_SIZE];
    describe_pending_error(text, sizeof text, !refusal && !interrupt);
    if (refusal) {  /* the slave's message names the call if it starts with the FMI name */
        if (strncmp(text, "fmi2", 4) == 0) queue_format(c, fmi2Error, "logStatusError", "%s: %s", c->name, text);
        else queue_format(c, fmi2Error, "logStatusError", "%s: %s refused: %s", c->name, call, text);
        return CALL_REFUSED;
    }
    if (interrupt) {
        queue_format(c, fmi2Error, "logStatusError", "%s: %s interrupted (KeyboardInterrupt); the instance "
                     "can only be reset, terminated or freed", c->name, call);
        c->interrupted = 1;
    } else {
        queue_format(c, fmi2Error, "logStatusError", "%s: %s failed: %s", c->name, call, text);
    }
    return CALL_FAILED;
}

/* Move the slave's log_queue to the pending messages. */
static void drain_log(Instance *c) {
    PyObject *queue;
    Py_ssize_t n;
    if (!c->slave) return;
    queue = P.PyObject_GetAttr(c->slave, name_log_queue);
    if (!queue) {
        P.PyErr_Clear();
        return;
    }
    n = P.PySequence_Size(queue);
    for (Py_ssize_t i = 0; i < n; ++i) {
        PyObject *m = P.PySequence_GetItem(queue, i), *status = NULL, *category = NULL, *msg = NULL;
        PyObject *cat_b = NULL, *msg_s = NULL, *msg_b = NULL;
        long code = fmi2OK;
        if (m) {
            status = P.PyObject_GetAttrString(m, "status");
            category = P.PyObject_GetAttrString(m, "category");
            msg = P.PyObject_GetAttrString(m, "msg");
        }
        if (status) code = P.PyLong_AsLong(status);
        if (category) cat_b = P.PyUnicode_AsUTF8String(category);
        if (msg) msg_s = P.PyObject_Str(msg);
        if (msg_s) msg_b = P.PyUnicode_AsUTF8String(msg_s);
        P.PyErr_Clear();
        if (code < fmi2OK || code > fmi2Fatal) code = fmi2Error;
        if (msg_b) {
            const char *cat = cat_b ? P.PyBytes_AsString(cat_b) : status_category((fmi2Status)code);
            queue_message(c, (fmi2Status)code, cat, P.PyBytes_AsString(msg_b));
        }
        PyObject *all[] = {m, status, category, msg, cat_b, msg_s, msg_b};
        for (size_t k = 0; k < sizeof all / sizeof all[0]; ++k)
            if (all[k]) P.Py_DecRef(all[k]);
    }
    if (n > 0 && P.PyList_SetSlice(queue, 0, n, NULL) != 0) P.PyErr_Clear();
    if (n < 0) P.PyErr_Clear();
    P.Py_DecRef(queue);
}

/* Tuple of n items (stolen); NULL if an item is NULL or memory is short. */
static PyObject *tuple_of(int n, PyObject *items[]) {
    PyObject *t = P.PyTuple_New(n);
    int complete = t != NULL;
    for (int i = 0; i < n; ++i) {
        if (!items[i]) complete = 0;
        else if (t) P.PyTuple_SetItem(t, i, items[i]);
        else P.Py_DecRef(items[i]);
    }
    if (t && !complete) {
        P.Py_DecRef(t);
        t = NULL;
    }
    if (!t) P.PyErr_Clear();
    return t;
}

/* Calls slave.<method>(*items) (items stolen). Returns the result, or NULL with the outcome
 * set and the message queued; the slave's log is drained. Must hold the GIL. */
static PyObject *call_slave(Instance *c, PyObject *method_name, const char *method, int n, PyObject *items[],
                            const CallInfo *ci, Outcome *outcome) {
    PyObject *bound = NULL, *result = NULL, *args = tuple_of(n, items);
    const char *call = ci->name;
    *outcome = CALL_OK;
    if (!args) {
        queue_format(c, fmi2Error, "logStatusError", "%s: %s: out of memory", c->name, call);
        *outcome = CALL_FAILED;
        return NULL;
    }
    if (!c->slave) {
        queue_format(c, fmi2Error, "logStatusError", "%s: %s: the slave object is gone after an earlier "
                     "failure (fmi2Reset or fmi2FreeInstance)", c->name, call);
        *outcome = CALL_FAILED;
        P.Py_DecRef(args);
        return NULL;
    }
    PyObject **slot = method_name == name_do_step ? &c->bound[BOUND_DO_STEP]
                      : method_name == name_get_real ? &c->bound[BOUND_GET_REAL]
                      : method_name == name_set_real ? &c->bound[BOUND_SET_REAL]
                      : method_name == name_fmi_step ? &c->bound[BOUND_FMI_STEP] : NULL;
    if (slot && *slot) {
        bound = *slot;
        P.Py_IncRef(bound);
    } else {
        bound = method_name ? P.PyObject_GetAttr(c->slave, method_name) : P.PyObject_GetAttrString(c->slave, method);
        if (bound && slot) {
            P.Py_IncRef(bound);
            *slot = bound;
        }
    }
    if (bound) result = P.PyObject_CallObject(bound, args);
    if (!result) *outcome = python_error(c, ci);
    if (bound) P.Py_DecRef(bound);
    P.Py_DecRef(args);
    drain_log(c);
    return result;
}

static PyObject *vr_list(const fmi2ValueReference vr[], size_t nvr) {
    PyObject *list = P.PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; list && i < nvr; ++i) {
        PyObject *v = P.PyLong_FromUnsignedLong(vr[i]);
        if (!v || P.PyList_SetItem(list, (Py_ssize_t)i, v) != 0) {
            P.Py_DecRef(list);
            list = NULL;
        }
    }
    return list;
}

/* The references as a tuple (a new reference), the cached one if they are the same as last
 * time in this cache; NULL if memory is short. Must hold the GIL. */
static PyObject *vr_tuple(VrCache *cache, const fmi2ValueReference vr[], size_t nvr) {
    PyObject *tuple;
    fmi2ValueReference *copy;
    if (cache->tuple && cache->nvr == nvr && memcmp(cache->vr, vr, nvr * sizeof *vr) == 0) {
        P.Py_IncRef(cache->tuple);
        return cache->tuple;
    }
    tuple = P.PyTuple_New((Py_ssize_t)nvr);
    for (size_t i = 0; tuple && i < nvr; ++i) {
        PyObject *v = P.PyLong_FromUnsignedLong(vr[i]);
        if (!v || P.PyTuple_SetItem(tuple, (Py_ssize_t)i, v) != 0) {
            P.Py_DecRef(tuple);
            tuple = NULL;
        }
    }
    if (!tuple) return NULL;
    copy = malloc(nvr * sizeof *vr);
    if (copy) {  /* without memory for the copy the tuple is simply not cached */
        memcpy(copy, vr, nvr * sizeof *vr);
        free(cache->vr);
        if (cache->tuple) P.Py_DecRef(cache->tuple);
        cache->vr = copy;
        cache->nvr = nvr;
        P.Py_IncRef(tuple);
        cache->tuple = tuple;
    }
    return tuple;
}

static void direct_disarm(Instance *c, int declined);
static Outcome direct_fetch(Instance *c);

/* Drop the methods looked up on the slave (with the GIL), before the slave object changes. */
static void forget_bound(Instance *c) {
    direct_disarm(c, 0);
    for (int k = 0; k < N_BOUND; ++k) {
        if (c->bound[k]) P.Py_DecRef(c->bound[k]);
        c->bound[k] = NULL;
    }
}

/* Drop the cached tuples (with the GIL) and the copies of the references. */
static void clear_vr_caches(Instance *c, int with_python) {
    for (int k = 0; k < N_VR_CACHES; ++k) {
        if (c->vr_cache[k].tuple && with_python) P.Py_DecRef(c->vr_cache[k].tuple);
        free(c->vr_cache[k].vr);
        c->vr_cache[k].vr = NULL;
        c->vr_cache[k].nvr = 0;
        c->vr_cache[k].tuple = NULL;
    }
}

static void describe_vrs(char *out, size_t size, const char *call, const fmi2ValueReference vr[], size_t nvr) {
    int n = snprintf(out, size, "%s(vr=[", call);
    for (size_t i = 0; i < nvr && n > 0 && (size_t)n < size - 16; ++i)
        n += snprintf(out + n, size - n, i ? ", %u" : "%u", vr[i]);
    if (n > 0 && (size_t)n < size) snprintf(out + n, size - n, "%s])", (size_t)n >= size - 16 ? ", ..." : "");
}

/* Entering and leaving a call that needs Python. */
typedef struct {
    PyGILState_STATE gil;
} PythonCall;

static int take_gil(Instance *c, const char *call, PythonCall *pc) {
    if (!python_alive()) {
        refuse(c, "%s: the Python interpreter is shutting down", call);
        return 0;
    }
    pc->gil = P.PyGILState_Ensure();
    return 1;
}

static Outcome direct_push(Instance *c);
static void direct_setup(Instance *c);
static void direct_free(Instance *c);

/* Enter Python for a call other than the direct ones: the slave first gets the inputs set
 * into the copies since its last step; unless the call only reads values (keep), the copies
 * are forgotten, since the call may change the values. */
static int enter_python_as(Instance *c, const char *call, PythonCall *pc, int keep) {
    if (!take_gil(c, call, pc)) return 0;
    if (c->direct.in_dirty && direct_push(c) != CALL_OK) {
        c->direct.in_known = c->direct.out_known = 0;
        P.PyGILState_Release(pc->gil);
        c->state = ST_ERROR;
        flush_messages(c);
        return 0;
    }
    if (!keep) {
        c->direct.in_known = c->direct.out_known = 0;
        direct_disarm(c, 0);
    }
    return 1;
}

static int enter_python(Instance *c, const char *call, PythonCall *pc) {
    return enter_python_as(c, call, pc, 0);
}

/* Leave Python and turn the outcome into a status; failures move to the error state. */
static fmi2Status leave_python(Instance *c, PythonCall *pc, Outcome outcome, fmi2Status ok_status) {
    P.PyGILState_Release(pc->gil);
    flush_messages(c);
    if (c->interrupted) {  /* after the logger, which may be Python code of the host */
        PyGILState_STATE gil = P.PyGILState_Ensure();
        P.PyErr_SetInterrupt();
        P.PyGILState_Release(gil);
        c->interrupted = 0;
    }
    if (outcome == CALL_FAILED) c->state = ST_ERROR;
    return outcome == CALL_OK ? ok_status : fmi2Error;
}

/* ------------------------------------------------------------------ FMI: inquiry, logging */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

static void free_categories(Instance *c) {
    for (size_t i = 0; i < c->n_categories; ++i) free(c->categories[i]);
    free(c->categories);
    c->categories = NULL;
    c->n_categories = 0;
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *c = live_instance(comp, "fmi2SetDebugLogging");
    PythonCall pc;
    Outcome outcome = CALL_OK;
    char **chosen = NULL;
    if (!c) return fmi2Error;
    if (nCategories > 0 && categories == NULL)
        return refuse(c, "fmi2SetDebugLogging: %zu categories but no array", nCategories);
    if (nCategories > 0) {
        if (!enter_python(c, "fmi2SetDebugLogging", &pc)) return fmi2Error;
        PyObject *args[] = {c->slave ? (P.Py_IncRef(c->slave), c->slave) : NULL};
        PyObject *tuple = c->slave ? tuple_of(1, args) : NULL;
        PyObject *known = tuple ? P.PyObject_CallObject(bootstrap_function("categories"), tuple) : NULL;
        if (tuple) P.Py_DecRef(tuple);
        if (!known) P.PyErr_Clear();
        chosen = calloc(nCategories, sizeof *chosen);
        for (size_t i = 0; chosen && i < nCategories && outcome == CALL_OK; ++i) {
            int found = 0;
            Py_ssize_t n = known ? P.PySequence_Size(known) : 0;
            for (Py_ssize_t k = 0; categories[i] && k < n && !found; ++k) {
                PyObject *item = P.PySequence_GetItem(known, k), *b = item ? P.PyUnicode_AsUTF8String(item) : NULL;
                found = b && strcmp(P.PyBytes_AsString(b), categories[i]) == 0;
                if (b) P.Py_DecRef(b);
                if (item) P.Py_DecRef(item);
                P.PyErr_Clear();
            }
            if (!found) {
                queue_format(c, fmi2Error, "logStatusError", "%s: fmi2SetDebugLogging refused: category '%s' is "
                             "not one of the FMU's log categories", c->name, categories[i] ? categories[i] : "NULL");
                outcome = CALL_REFUSED;
            } else {
                chosen[i] = copy_string(categories[i]);
            }
        }
        if (known) P.Py_DecRef(known);
        if (!chosen) outcome = CALL_REFUSED;
        leave_python(c, &pc, CALL_OK, fmi2OK);
        if (outcome != CALL_OK) {
            for (size_t i = 0; chosen && i < nCategories; ++i) free(chosen[i]);
            free(chosen);
            return fmi2Error;
        }
    }
    free_categories(c);
    c->debug_logging = loggingOn ? 1 : 0;
    c->categories = chosen;
    c->n_categories = chosen ? nCategories : 0;
    return fmi2OK;
}

/* ------------------------------------------------------------------ FMI: creation */

static PyObject *create_slave(Instance *c, Outcome *outcome) {
    PyObject *items[] = {P.PyUnicode_FromString(c->module), P.PyUnicode_FromString(c->resources),
                         P.PyUnicode_FromString(c->name), P.PyBool_FromLong(c->visible)};
    PyObject *args = tuple_of(4, items), *slave = NULL;
    *outcome = CALL_OK;
    if (args) slave = P.PyObject_CallObject(bootstrap_function("create"), args);
    if (!slave) {
        CallInfo ci = {"fmi2Instantiate (creating the Python slave)", NULL, 0, 0, 0.0, 0.0};
        if (P.PyErr_Occurred()) python_error(c, &ci);
        *outcome = CALL_FAILED;
    }
    if (args) P.Py_DecRef(args);
    return slave;
}

static void free_instance_memory(Instance *c) {
    free_categories(c);
    for (size_t i = 0; i < c->n_strings; ++i) free(c->strings[i]);
    free(c->strings);
    for (size_t i = 0; i < c->n_pending; ++i) {
        free(c->pending[i].category);
        free(c->pending[i].text);
    }
    free(c->pending);
    direct_free(c);
    free(c->name);
    free(c->resources);
    free(c->module);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    char path[PATH_MAX], why[MESSAGE_SIZE];
    Config *cfg = NULL;
    Instance *c = NULL;
    PythonCall pc;
    Outcome outcome;
    note_library_name();
    if (functions == NULL) {
        report_stderr("fmi2Instantiate: no callback functions given (NULL)");
        return NULL;
    }
    c = calloc(1, sizeof *c);
    cfg = malloc(sizeof *cfg);
    if (!c || !cfg) {
        report_stderr("fmi2Instantiate: out of memory");
        goto fail_silent;
    }
    c->magic = INSTANCE_MAGIC;
    c->logger = functions->logger;
    c->env = functions->componentEnvironment;
    c->debug_logging = loggingOn ? 1 : 0;
    c->visible = visible;
    c->state = ST_INSTANTIATED;
    c->name = copy_string(instanceName ? instanceName : "");
    if (!c->name) goto fail_silent;
    if (instanceName == NULL || instanceName[0] == '\0') {
        queue_format(c, fmi2Error, "logStatusError", "fmi2Instantiate: the instance name is %s",
                     instanceName ? "empty" : "NULL");
        goto fail;
    }
    if (fmuType != fmi2CoSimulation) {
        queue_format(c, fmi2Error, "logStatusError", "%s: fmi2Instantiate: fmuType = %d, but this FMU supports "
                     "co-simulation only (fmi2CoSimulation = %d)", c->name, (int)fmuType, (int)fmi2CoSimulation);
        goto fail;
    }
    if (!resource_path(fmuResourceLocation, path, sizeof path, why, sizeof why)) {
        queue_format(c, fmi2Error, "logStatusError", "%s: fmi2Instantiate: %s", c->name, why);
        goto fail;
    }
    if (!is_directory(path)) {
        queue_format(c, fmi2Error, "logStatusError", "%s: fmi2Instantiate: the resource folder '%s' (from '%s') "
                     "does not exist", c->name, path, fmuResourceLocation);
        goto fail;
    }
    if (!read_config(path, cfg, why, sizeof why)) {
        queue_format(c, fmi2Error, "logStatusError", "%s: fmi2Instantiate: %s", c->name, why);
        goto fail;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, cfg->guid) != 0) {
        queue_format(c, fmi2Error, "logStatusError", "%s: fmi2Instantiate: GUID '%s' is not this FMU's ('%s' in "
                     "its modelDescription.xml)", c->name, fmuGUID ? fmuGUID : "NULL", cfg->guid);
        goto fail;
    }
    c->resources = copy_string(path);
    c->module = copy_string(cfg->module);
    if (!c->resources || !c->module) goto fail;
    if (!ensure_python(cfg, why, sizeof why)) {
        queue_format(c, fmi2Error, "logStatusError", "%s: fmi2Instantiate: %s", c->name, why);
        goto fail;
    }
    if (!enter_python(c, "fmi2Instantiate", &pc)) goto fail;
    c->slave = create_slave(c, &outcome);
    direct_setup(c);
    drain_log(c);
    P.PyGILState_Release(pc.gil);
    if (!c->slave) goto fail;
    free(cfg);
    flush_messages(c);
    add_instance(c);
    return c;
fail:
    flush_messages(c);
fail_silent:
    if (c) {
        free_instance_memory(c);
        free(c);
    }
    free(cfg);
    return NULL;
}

static void free_states(Instance *c);

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = live_instance(comp, "fmi2FreeInstance");
    if (!c || !remove_instance(c)) return;
    if (python_alive() && (c->slave || c->states || c->vr_cache[CACHE_GET_REAL].tuple
                           || c->vr_cache[CACHE_SET_REAL].tuple)) {
        PyGILState_STATE gil = P.PyGILState_Ensure();
        free_states(c);
        clear_vr_caches(c, 1);
        forget_bound(c);
        if (c->slave) P.Py_DecRef(c->slave);
        c->slave = NULL;
        P.PyGILState_Release(gil);
    }
    clear_vr_caches(c, 0);  /* the copies; the tuples stay with a Python that is shutting down */
    free_instance_memory(c);
    bury(c);
}

/* ------------------------------------------------------------------ FMI: modes */

/* Calls a method without result (None) and maps the outcome. */
static fmi2Status simple_call(Instance *c, PythonCall *entered, const char *method, int n, PyObject *items[],
                              const char *call, int next_state) {
    PythonCall own, *pc = entered ? entered : &own;
    Outcome outcome;
    if (!entered && !enter_python(c, call, &own)) return fmi2Error;
    CallInfo ci = {call, NULL, 0, 0, 0.0, 0.0};
    PyObject *r = call_slave(c, NULL, method, n, items, &ci, &outcome);
    if (r) P.Py_DecRef(r);
    fmi2Status status = leave_python(c, pc, outcome, fmi2OK);
    if (outcome == CALL_OK && next_state) c->state = next_state;
    return status;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = live_instance(comp, "fmi2SetupExperiment");
    PythonCall pc;
    if (!c || !allowed(c, ST_INSTANTIATED, "fmi2SetupExperiment")) return fmi2Error;
    if (!isfinite(startTime) || (stopTimeDefined && (!isfinite(stopTime) || stopTime < startTime)) ||
        (toleranceDefined && !(tolerance > 0.0)))
        return refuse(c, "fmi2SetupExperiment(startTime=%g, stopTime=%g%s, tolerance=%g%s) refused: the start time "
                      "must be finite, a stop time finite and not before it, a tolerance positive", startTime,
                      stopTime, stopTimeDefined ? "" : " (undefined)", tolerance, toleranceDefined ? "" : " (undefined)");
    if (!enter_python(c, "fmi2SetupExperiment", &pc)) return fmi2Error;
    PyObject *items[] = {P.PyFloat_FromDouble(startTime),
                         stopTimeDefined ? P.PyFloat_FromDouble(stopTime) : (P.Py_IncRef(PY_NONE), PY_NONE),
                         toleranceDefined ? P.PyFloat_FromDouble(tolerance) : (P.Py_IncRef(PY_NONE), PY_NONE)};
    return simple_call(c, &pc, "setup_experiment", 3, items, "fmi2SetupExperiment", 0);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = live_instance(comp, "fmi2EnterInitializationMode");
    if (!c || !allowed(c, ST_INSTANTIATED, "fmi2EnterInitializationMode")) return fmi2Error;
    return simple_call(c, NULL, "enter_initialization_mode", 0, NULL, "fmi2EnterInitializationMode", ST_INITIALIZATION);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = live_instance(comp, "fmi2ExitInitializationMode");
    if (!c || !allowed(c, ST_INITIALIZATION, "fmi2ExitInitializationMode")) return fmi2Error;
    c->last_successful_time = 0.0;
    return simple_call(c, NULL, "exit_initialization_mode", 0, NULL, "fmi2ExitInitializationMode", ST_STEP_COMPLETE);
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = live_instance(comp, "fmi2Terminate");
    fmi2Status status;
    if (!c || !allowed(c, MASK_TERMINATE, "fmi2Terminate")) return fmi2Error;
    if (c->state == ST_ERROR || !c->slave) {  /* nothing more to ask the slave after a failure */
        c->state = ST_TERMINATED;
        return fmi2OK;
    }
    status = simple_call(c, NULL, "terminate", 0, NULL, "fmi2Terminate", ST_TERMINATED);
    if (c->state == ST_ERROR) c->state = ST_TERMINATED;  /* terminated all the same */
    return status;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = live_instance(comp, "fmi2Reset");
    PythonCall pc;
    Outcome outcome;
    if (!c || !allowed(c, ST_ANY, "fmi2Reset")) return fmi2Error;
    if (!enter_python(c, "fmi2Reset", &pc)) return fmi2Error;
    free_states(c);
    forget_bound(c);
    if (c->slave) P.Py_DecRef(c->slave);
    c->slave = create_slave(c, &outcome);
    direct_setup(c);
    drain_log(c);
    fmi2Status status = leave_python(c, &pc, outcome, fmi2OK);
    if (c->slave) {
        c->state = ST_INSTANTIATED;
        c->last_successful_time = 0.0;
    }
    return status;
}

/* ------------------------------------------------------------------ FMI: values */

typedef enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING } ValueType;

static const char *const GET_METHOD[] = {"get_real", "get_integer", "get_boolean", "get_string"};
static const char *const SET_METHOD[] = {"set_real", "set_integer", "set_boolean", "set_string"};
static const char *const GET_CALL[] = {"fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString"};
static const char *const SET_CALL[] = {"fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"};

static void clear_strings(Instance *c) {
    for (size_t i = 0; i < c->n_strings; ++i) free(c->strings[i]);
    free(c->strings);
    c->strings = NULL;
    c->n_strings = 0;
}

/* Converts one result item into the host's array; 0 with a message on a bad item. */
static int store_item(Instance *c, ValueType type, PyObject *item, void *values, size_t i, const CallInfo *ci) {
    char call[512];
    switch (type) {
    case T_REAL: {
        double v = P.PyFloat_AsDouble(item);
        if (v == -1.0 && P.PyErr_Occurred()) break;
        ((fmi2Real *)values)[i] = v;
        return 1;
    }
    case T_INTEGER: {
        long v = P.PyLong_AsLong(item);
        if (v == -1 && P.PyErr_Occurred()) break;
        if (v < INT_MIN || v > INT_MAX) {
            queue_format(c, fmi2Error, "logStatusError", "%s: %s: value %ld at position %zu does not fit an "
                         "fmi2Integer", c->name, call_text(ci, call, sizeof call), v, i);
            return 0;
        }
        ((fmi2Integer *)values)[i] = (fmi2Integer)v;
        return 1;
    }
    case T_BOOLEAN: {
        int v = P.PyObject_IsTrue(item);
        if (v < 0) break;
        ((fmi2Boolean *)values)[i] = v ? fmi2True : fmi2False;
        return 1;
    }
    case T_STRING: {
        PyObject *b = P.PyUnicode_AsUTF8String(item);
        char *s = b ? copy_string(P.PyBytes_AsString(b)) : NULL;
        if (b) P.Py_DecRef(b);
        if (!s) break;
        c->strings[c->n_strings++] = s;
        ((fmi2String *)values)[i] = s;
        return 1;
    }
    }
    if (P.PyErr_Occurred()) {
        char text[MESSAGE_SIZE];
        describe_pending_error(text, sizeof text, 0);
        queue_format(c, fmi2Error, "logStatusError", "%s: %s: result %zu is not a %s value: %s", c->name,
                     call_text(ci, call, sizeof call), i, GET_METHOD[type] + 4, text);
    }
    return 0;
}

/* The n values of a slave's result (a sequence, one per value reference) into the host's
 * array; a message where it is not that. The GIL is held; the result stays the caller's. */
static Outcome store_values(Instance *c, ValueType type, PyObject *result, void *values, size_t n,
                            const CallInfo *ci) {
    char what[512];
    Outcome outcome = CALL_OK;
    int is_list = (P.PyType_GetFlags(Py_TYPE(result)) & Py_TPFLAGS_LIST_SUBCLASS) != 0;
    Py_ssize_t size = P.PySequence_Size(result);
    if (size != (Py_ssize_t)n) {
        P.PyErr_Clear();
        queue_format(c, fmi2Error, "logStatusError", "%s: %s: the slave returned %zd values for %zu value "
                     "references", c->name, call_text(ci, what, sizeof what), size, n);
        outcome = CALL_FAILED;
    }
    for (size_t i = 0; outcome == CALL_OK && i < n; ++i) {  /* a list: borrowed items, no copies */
        PyObject *item = is_list ? P.PyList_GetItem(result, (Py_ssize_t)i) : P.PySequence_GetItem(result, (Py_ssize_t)i);
        if (type == T_STRING && !c->strings) outcome = CALL_FAILED;
        else if (!item || !store_item(c, type, item, values, i, ci)) outcome = CALL_FAILED;
        if (item && !is_list) P.Py_DecRef(item);
    }
    P.PyErr_Clear();
    return outcome;
}

/* ------------------------------------------------------------------ direct values */

static void direct_free(Instance *c) {
    free(c->direct.in);
    free(c->direct.out);
    free(c->direct.in_vr);
    memset(&c->direct, 0, sizeof c->direct);
}

/* Reads the slave's fmi_io (with the GIL). Without it, or where it is not two runs of
 * value references that do not overlap, every value call goes through Python. */
static void direct_setup(Instance *c) {
    Direct *d = &c->direct;
    long v[4] = {-1, -1, -1, -1};
    int ok = 0;
    direct_disarm(c, 0);
    direct_free(c);
    PyObject *io = c->slave ? P.PyObject_GetAttr(c->slave, name_fmi_io) : NULL;
    if (io && io != PY_NONE && P.PySequence_Size(io) == 4) {
        ok = 1;
        for (Py_ssize_t k = 0; k < 4 && ok; ++k) {
            PyObject *item = P.PySequence_GetItem(io, k);
            v[k] = item ? P.PyLong_AsLong(item) : -1;
            ok = v[k] >= 0 && v[k] <= INT_MAX;
            if (item) P.Py_DecRef(item);
        }
    }
    if (io) P.Py_DecRef(io);
    P.PyErr_Clear();
    ok = ok && (v[0] + v[1] <= v[2] || v[2] + v[3] <= v[0]);
    if (ok) {
        PyObject *step = P.PyObject_GetAttr(c->slave, name_fmi_step);
        if (step) {  /* kept for the steps (see call_slave) */
            if (c->bound[BOUND_FMI_STEP]) P.Py_DecRef(c->bound[BOUND_FMI_STEP]);
            c->bound[BOUND_FMI_STEP] = step;
        }
        P.PyErr_Clear();
        ok = step != NULL;
    }
    if (!ok) return;
    d->in0 = (fmi2ValueReference)v[0];
    d->n_in = (size_t)v[1];
    d->out0 = (fmi2ValueReference)v[2];
    d->n_out = (size_t)v[3];
    d->in = d->n_in ? calloc(d->n_in, sizeof *d->in) : NULL;
    d->in_vr = d->n_in ? calloc(d->n_in, sizeof *d->in_vr) : NULL;
    d->out = d->n_out ? calloc(d->n_out, sizeof *d->out) : NULL;
    if ((d->n_in && (!d->in || !d->in_vr)) || (d->n_out && !d->out)) {  /* without memory: through Python */
        direct_free(c);
        return;
    }
    for (size_t k = 0; k < d->n_in; ++k) d->in_vr[k] = d->in0 + (fmi2ValueReference)k;
    PyObject *hook = P.PyObject_GetAttr(c->slave, name_fmi_hook);
    d->hookable = hook != NULL;
    if (hook) P.Py_DecRef(hook);
    P.PyErr_Clear();
    d->enabled = 1;
}

/* A list of n floats (a new reference), or NULL. */
static PyObject *float_list(const double *x, size_t n) {
    PyObject *list = P.PyList_New((Py_ssize_t)n);
    for (size_t i = 0; list && i < n; ++i) {
        PyObject *v = P.PyFloat_FromDouble(x[i]);
        if (!v || P.PyList_SetItem(list, (Py_ssize_t)i, v) != 0) {
            P.Py_DecRef(list);
            list = NULL;
        }
    }
    return list;
}

/* Gives the slave the inputs set into the copies since its last step (with the GIL). */
static Outcome direct_push(Instance *c) {
    Direct *d = &c->direct;
    Outcome outcome;
    CallInfo ci = {"fmi2SetReal (the inputs set before this call)", d->in_vr, d->n_in, 0, 0.0, 0.0};
    PyObject *items[] = {vr_tuple(&c->vr_cache[CACHE_INPUTS], d->in_vr, d->n_in), float_list(d->in, d->n_in)};
    PyObject *r = call_slave(c, name_set_real, "set_real", 2, items, &ci, &outcome);
    if (r) P.Py_DecRef(r);
    if (outcome == CALL_OK) d->in_dirty = 0;
    return outcome;
}

/* Steps without fmi_step. Once a step of size h through fmi_step succeeded, the slave's
 * fmi_hook(h) may arm the instance: (hook, nominal step, grid tolerance, list of Real values).
 * A later step of size h whose inputs are all finite is then taken here, as fmi_step would
 * take it: the inputs stored into the list at the first input, the end time snapped to the
 * grid of the nominal step (within the tolerance), the hook called with (end time, nominal
 * step, inputs), and a list of finite floats, one per output, stored into the list at the
 * first output and into the copies; any other result goes to the slave's fmi_outputs, an
 * Exception to its fmi_step_failed. Every other call that enters Python, and every step
 * through fmi_step, disarms it (fmus/support.py, AuvSlave.fmi_hook, states the contract). */

/* Drops the armed hook (with the GIL); declined: fmi_hook said None for this stretch. */
static void direct_disarm(Instance *c, int declined) {
    Direct *d = &c->direct;
    PyObject *held[] = {d->hook, d->real, d->nominal};
    for (int k = 0; k < 3; ++k) if (held[k]) P.Py_DecRef(held[k]);
    d->hook = d->real = d->nominal = NULL;
    d->declined = declined;
}

/* A float item of a sequence, or NAN. */
static double float_item(PyObject *seq, Py_ssize_t k) {
    PyObject *item = P.PySequence_GetItem(seq, k);
    double v = item && Py_TYPE(item) == P.PyFloat_Type ? P.PyFloat_AsDouble(item) : NAN;
    if (item) P.Py_DecRef(item);
    return v;
}

/* After a step of step_size through fmi_step succeeded (with the GIL): asks fmi_hook. Without
 * a usable answer the steps go on through fmi_step. An exception in fmi_hook is not the
 * step's: it is dropped (a KeyboardInterrupt is raised again for the host). */
static void direct_arm(Instance *c, double step_size) {
    Direct *d = &c->direct;
    PyObject *method, *args = NULL, *r = NULL, *hook = NULL, *real = NULL, *nominal = NULL;
    if (!d->hookable || d->declined || !c->slave) return;
    method = P.PyObject_GetAttr(c->slave, name_fmi_hook);
    if (method) {
        PyObject *items[] = {P.PyFloat_FromDouble(step_size)};
        args = tuple_of(1, items);
    }
    if (args) r = P.PyObject_CallObject(method, args);
    if (!r && P.PyErr_Occurred() && P.PyErr_GivenExceptionMatches(P.PyErr_Occurred(), *P.PyExc_KeyboardInterrupt))
        c->interrupted = 1;
    if (r && r != PY_NONE && P.PySequence_Size(r) == 4) {
        hook = P.PySequence_GetItem(r, 0);
        nominal = P.PySequence_GetItem(r, 1);
        real = P.PySequence_GetItem(r, 3);
        double h = float_item(r, 1), tolerance = float_item(r, 2);
        size_t end_in = d->in0 + d->n_in, end_out = d->out0 + d->n_out;
        Py_ssize_t size = real ? P.PySequence_Size(real) : -1;
        if (hook && P.PyCallable_Check(hook) && real && (P.PyType_GetFlags(Py_TYPE(real)) & Py_TPFLAGS_LIST_SUBCLASS)
            && size >= 0 && (size_t)size >= (end_in > end_out ? end_in : end_out)
            && isfinite(h) && h > 0.0 && isfinite(tolerance) && tolerance >= 0.0) {
            d->hook = hook;
            d->real = real;
            d->nominal = nominal;
            d->step_size = step_size;
            d->h = h;
            d->tolerance = tolerance;
            hook = real = nominal = NULL;
        }
    } else if (r == PY_NONE) {
        d->declined = 1;
    }
    PyObject *dropped[] = {method, args, r, hook, real, nominal};
    for (int k = 0; k < 6; ++k) if (dropped[k]) P.Py_DecRef(dropped[k]);
    P.PyErr_Clear();
}

/* Stores the items of list from index k0 of the slave's Real values list (with the GIL). */
static int store_into_real(PyObject *real, size_t k0, PyObject *list, size_t n) {
    for (size_t k = 0; k < n; ++k) {
        PyObject *item = P.PyList_GetItem(list, (Py_ssize_t)k);
        if (!item) return 0;
        P.Py_IncRef(item);
        if (P.PyList_SetItem(real, (Py_ssize_t)(k0 + k), item) != 0) return 0;
    }
    return 1;
}

/* A step through the armed hook (with the GIL; see "Steps without fmi_step"). Returns 0
 * where fmi_step must take the step (nothing was changed that fmi_step would not change the
 * same way); else 1 with *r: NULL (the outputs are in the copies, or the outcome failed) or
 * what fmi_outputs or fmi_step_failed returned. */
static int direct_hook_step(Instance *c, double t, double step_size, const CallInfo *ci, PyObject **r,
                            Outcome *outcome) {
    Direct *d = &c->direct;
    PyObject *inputs, *args, *y;
    *r = NULL;
    *outcome = CALL_OK;
    if (!d->hook || step_size != d->step_size) return 0;
    if (!d->in_known && d->n_in > 0 && direct_fetch(c) != CALL_OK) {  /* the host has set none of them */
        *outcome = CALL_FAILED;
        return 1;
    }
    for (size_t k = 0; k < d->n_in; ++k)
        if (!isfinite(d->in[k])) return 0;
    double t_next = t + step_size, q = t_next / d->h;
    if (!isfinite(q)) return 0;
    double n = nearbyint(q);  /* Python's round: to the nearest, ties to even */
    if (fabs(n * d->h - t_next) <= d->tolerance) t_next = n * d->h;
    inputs = float_list(d->in, d->n_in);
    if (!inputs || (d->in_dirty && !store_into_real(d->real, d->in0, inputs, d->n_in))) {
        if (inputs) P.Py_DecRef(inputs);
        P.PyErr_Clear();
        return 0;
    }
    d->in_dirty = 0;
    P.Py_IncRef(d->nominal);
    PyObject *items[] = {P.PyFloat_FromDouble(t_next), d->nominal, inputs};
    args = tuple_of(3, items);
    if (!args) return 0;
    y = P.PyObject_CallObject(d->hook, args);
    P.Py_DecRef(args);
    if (y && (P.PyType_GetFlags(Py_TYPE(y)) & Py_TPFLAGS_LIST_SUBCLASS) && P.PySequence_Size(y) == (Py_ssize_t)d->n_out) {
        size_t k = 0;
        for (; k < d->n_out; ++k) {
            PyObject *item = P.PyList_GetItem(y, (Py_ssize_t)k);
            if (!item || Py_TYPE(item) != P.PyFloat_Type) break;
            d->out[k] = P.PyFloat_AsDouble(item);
            if (!isfinite(d->out[k])) break;
        }
        if (k == d->n_out && store_into_real(d->real, d->out0, y, d->n_out)) {
            P.Py_DecRef(y);
            d->out_known = 1;
            drain_log(c);
            return 1;
        }
        P.PyErr_Clear();
    }
    direct_disarm(c, 0);  /* what follows is fmi_step's: refusals, failures */
    if (y) {
        PyObject *rest[] = {P.PyFloat_FromDouble(t), y};
        *r = call_slave(c, name_fmi_outputs, "fmi_outputs", 2, rest, ci, outcome);
        return 1;
    }
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    P.PyErr_Fetch(&type, &value, &tb);
    if (type && P.PyErr_GivenExceptionMatches(type, *P.PyExc_Exception)) {
        P.PyErr_NormalizeException(&type, &value, &tb);
        PyObject *failed[] = {P.PyFloat_FromDouble(t), value ? value : (P.Py_IncRef(PY_NONE), PY_NONE)};
        P.Py_DecRef(type);
        if (tb) P.Py_DecRef(tb);
        *r = call_slave(c, name_fmi_step_failed, "fmi_step_failed", 2, failed, ci, outcome);
    } else {
        P.PyErr_Restore(type, value, tb);
        *outcome = python_error(c, ci);
        drain_log(c);
    }
    return 1;
}

/* Reads the slave's inputs into the copies (with the GIL). */
static Outcome direct_fetch(Instance *c) {
    Direct *d = &c->direct;
    Outcome outcome;
    CallInfo ci = {"fmi2SetReal (reading the other inputs)", d->in_vr, d->n_in, 0, 0.0, 0.0};
    PyObject *items[] = {vr_tuple(&c->vr_cache[CACHE_INPUTS], d->in_vr, d->n_in)};
    PyObject *r = call_slave(c, name_get_real, "get_real", 1, items, &ci, &outcome);
    if (r) {
        outcome = store_values(c, T_REAL, r, d->in, d->n_in, &ci);
        P.Py_DecRef(r);
    }
    d->in_known = outcome == CALL_OK;
    return outcome;
}

/* fmi2SetReal of inputs in Step Mode, into the copies: 1 if served (with *status), 0 if
 * the call must go through Python. Inputs the call does not set are read from the slave
 * once, where the copies do not hold them. */
static int direct_set(Instance *c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[],
                      fmi2Status *status) {
    Direct *d = &c->direct;
    int whole = nvr == d->n_in;
    if (!d->enabled || c->state != ST_STEP_COMPLETE) return 0;
    for (size_t i = 0; i < nvr; ++i) {
        if (vr[i] - d->in0 >= d->n_in) return 0;  /* unsigned: below in0 wraps around */
        whole = whole && vr[i] == d->in0 + i;
    }
    *status = fmi2OK;
    if (!d->in_known && !whole) {
        PythonCall pc;
        if (!take_gil(c, "fmi2SetReal", &pc)) {
            *status = fmi2Error;
            return 1;
        }
        Outcome outcome = direct_fetch(c);
        drain_log(c);
        *status = leave_python(c, &pc, outcome, fmi2OK);
        if (outcome != CALL_OK) return 1;
    }
    for (size_t i = 0; i < nvr; ++i) d->in[vr[i] - d->in0] = value[i];
    d->in_known = 1;
    d->in_dirty = 1;
    return 1;
}

/* fmi2GetReal in Step Mode from the copies: 1 if every value is held there (copied into
 * value), 0 if the call must go through Python. */
static int direct_get(Instance *c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    const Direct *d = &c->direct;
    if (!d->enabled || c->state != ST_STEP_COMPLETE) return 0;
    for (size_t i = 0; i < nvr; ++i) {
        if (!((d->out_known && vr[i] - d->out0 < d->n_out) || (d->in_known && vr[i] - d->in0 < d->n_in))) return 0;
    }
    for (size_t i = 0; i < nvr; ++i)
        value[i] = d->out_known && vr[i] - d->out0 < d->n_out ? d->out[vr[i] - d->out0] : d->in[vr[i] - d->in0];
    return 1;
}

static fmi2Status get_values(fmi2Component comp, ValueType type, const fmi2ValueReference vr[], size_t nvr,
                             void *values) {
    const char *call = GET_CALL[type];
    Instance *c = live_instance(comp, call);
    PythonCall pc;
    Outcome outcome;
    CallInfo ci = {call, vr, nvr, 0, 0.0, 0.0};
    if (!c || !allowed(c, MASK_GET, call)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (vr == NULL || values == NULL)
        return refuse(c, "%s: nvr = %zu, but the value-reference or value array is NULL", call, nvr);
    if (type == T_REAL && direct_get(c, vr, nvr, values)) return fmi2OK;
    if (!enter_python_as(c, call, &pc, 1)) return fmi2Error;  /* reading: the copies stay */
    if (type == T_STRING) {
        clear_strings(c);
        c->strings = calloc(nvr, sizeof *c->strings);
    }
    PyObject *items[] = {type == T_REAL ? vr_tuple(&c->vr_cache[CACHE_GET_REAL], vr, nvr) : vr_list(vr, nvr)};
    PyObject *result = call_slave(c, type == T_REAL ? name_get_real : NULL, GET_METHOD[type], 1, items, &ci,
                                  &outcome);
    if (result) {
        outcome = store_values(c, type, result, values, nvr, &ci);
        P.Py_DecRef(result);
    }
    return leave_python(c, &pc, outcome, fmi2OK);
}

/* One value from the host as a Python object, or NULL with a refusal message. */
static PyObject *value_object(Instance *c, ValueType type, const void *values, size_t i,
                              const fmi2ValueReference vr[], const char *call) {
    switch (type) {
    case T_REAL: return P.PyFloat_FromDouble(((const fmi2Real *)values)[i]);
    case T_INTEGER: return P.PyLong_FromLong(((const fmi2Integer *)values)[i]);
    case T_BOOLEAN: return P.PyBool_FromLong(((const fmi2Boolean *)values)[i] != fmi2False);
    case T_STRING: {
        const char *s = ((const fmi2String *)values)[i];
        PyObject *o;
        if (s == NULL) {
            queue_format(c, fmi2Error, "logStatusError", "%s: %s refused: the value of vr %u is NULL", c->name,
                         call, vr[i]);
            return NULL;
        }
        o = P.PyUnicode_DecodeUTF8(s, (Py_ssize_t)strlen(s), "strict");
        if (!o) {
            P.PyErr_Clear();
            queue_format(c, fmi2Error, "logStatusError", "%s: %s refused: the value of vr %u is not valid UTF-8",
                         c->name, call, vr[i]);
        }
        return o;
    }
    }
    return NULL;
}

static fmi2Status set_values(fmi2Component comp, ValueType type, const fmi2ValueReference vr[], size_t nvr,
                             const void *values) {
    const char *call = SET_CALL[type];
    Instance *c = live_instance(comp, call);
    PythonCall pc;
    Outcome outcome = CALL_OK;
    CallInfo ci = {call, vr, nvr, 0, 0.0, 0.0};
    if (!c || !allowed(c, MASK_SET, call)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (vr == NULL || values == NULL)
        return refuse(c, "%s: nvr = %zu, but the value-reference or value array is NULL", call, nvr);
    fmi2Status direct_status;
    if (type == T_REAL && direct_set(c, vr, nvr, values, &direct_status)) return direct_status;
    if (!enter_python(c, call, &pc)) return fmi2Error;
    PyObject *list = P.PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; list && i < nvr; ++i) {
        PyObject *v = value_object(c, type, values, i, vr, call);
        if (!v) {
            outcome = CALL_REFUSED;
            P.Py_DecRef(list);
            list = NULL;
        } else {
            P.PyList_SetItem(list, (Py_ssize_t)i, v);
        }
    }
    if (outcome == CALL_OK) {
        PyObject *items[] = {type == T_REAL ? vr_tuple(&c->vr_cache[CACHE_SET_REAL], vr, nvr) : vr_list(vr, nvr),
                             list};
        PyObject *r = call_slave(c, type == T_REAL ? name_set_real : NULL, SET_METHOD[type], 2, items, &ci,
                                 &outcome);
        if (r) P.Py_DecRef(r);
    }
    return leave_python(c, &pc, outcome, fmi2OK);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return get_values(c, T_REAL, vr, nvr, value);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return get_values(c, T_INTEGER, vr, nvr, value);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    return get_values(c, T_BOOLEAN, vr, nvr, value);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return get_values(c, T_STRING, vr, nvr, (void *)value);
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return set_values(c, T_REAL, vr, nvr, value);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    return set_values(c, T_INTEGER, vr, nvr, value);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    return set_values(c, T_BOOLEAN, vr, nvr, value);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    return set_values(c, T_STRING, vr, nvr, (const void *)value);
}

/* ------------------------------------------------------------------ FMI: FMU state */

static void free_states(Instance *c) {  /* with the GIL */
    while (c->states) {
        StateCopy *s = c->states;
        c->states = s->next;
        if (s->value) P.Py_DecRef(s->value);
        memset(s->magic, 0, STATE_MAGIC_SIZE);
        free(s);
    }
}

static StateCopy *own_state(Instance *c, fmi2FMUstate state, const char *call) {
    for (StateCopy *s = c->states; s; s = s->next)
        if (s == (StateCopy *)state) return s;
    refuse(c, "%s: %p is not an FMU state of this instance (freed, or made by another instance: move states "
           "between instances with fmi2SerializeFMUstate)", call, state);
    return NULL;
}

static StateCopy *new_state(Instance *c, PyObject *value, int fmu_state) {
    StateCopy *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    memcpy(s->magic, STATE_MAGIC, STATE_MAGIC_SIZE);
    s->owner = c;
    s->value = value;
    s->fmu_state = fmu_state;
    s->next = c->states;
    c->states = s;
    return s;
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = live_instance(comp, "fmi2GetFMUstate");
    PythonCall pc;
    Outcome outcome;
    StateCopy *target = NULL;
    if (!c || !allowed(c, ST_ANY, "fmi2GetFMUstate")) return fmi2Error;
    if (FMUstate == NULL) return refuse(c, "fmi2GetFMUstate: the state pointer is NULL");
    if (*FMUstate != NULL && (target = own_state(c, *FMUstate, "fmi2GetFMUstate")) == NULL) return fmi2Error;
    if (!enter_python(c, "fmi2GetFMUstate", &pc)) return fmi2Error;
    CallInfo ci = {"fmi2GetFMUstate", NULL, 0, 0, 0.0, 0.0};
    PyObject *value = call_slave(c, NULL, "_get_fmu_state", 0, NULL, &ci, &outcome);
    if (value) {
        if (target) {
            P.Py_DecRef(target->value);
            target->value = value;
            target->fmu_state = c->state;
        } else if ((target = new_state(c, value, c->state)) == NULL) {
            P.Py_DecRef(value);
            queue_format(c, fmi2Error, "logStatusError", "%s: fmi2GetFMUstate: out of memory", c->name);
            outcome = CALL_REFUSED;
        } else {
            *FMUstate = target;
        }
    }
    return leave_python(c, &pc, outcome, fmi2OK);
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    Instance *c = live_instance(comp, "fmi2SetFMUstate");
    PythonCall pc;
    Outcome outcome;
    StateCopy *s;
    if (!c || !allowed(c, ST_ANY, "fmi2SetFMUstate")) return fmi2Error;
    if ((s = own_state(c, FMUstate, "fmi2SetFMUstate")) == NULL) return fmi2Error;
    if (!enter_python(c, "fmi2SetFMUstate", &pc)) return fmi2Error;
    P.Py_IncRef(s->value);
    PyObject *items[] = {s->value};
    CallInfo ci = {"fmi2SetFMUstate", NULL, 0, 0, 0.0, 0.0};
    PyObject *r = call_slave(c, NULL, "_set_fmu_state", 1, items, &ci, &outcome);
    if (r) P.Py_DecRef(r);
    fmi2Status status = leave_python(c, &pc, outcome, fmi2OK);
    if (outcome == CALL_OK) c->state = s->fmu_state;
    return status;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = live_instance(comp, "fmi2FreeFMUstate");
    PythonCall pc;
    if (!c) return fmi2Error;
    if (FMUstate == NULL || *FMUstate == NULL) return fmi2OK;  /* nothing to free */
    StateCopy *s = own_state(c, *FMUstate, "fmi2FreeFMUstate");
    if (!s) return fmi2Error;
    for (StateCopy **p = &c->states; *p; p = &(*p)->next)
        if (*p == s) {
            *p = s->next;
            break;
        }
    if (python_alive() && enter_python(c, "fmi2FreeFMUstate", &pc)) {
        P.Py_DecRef(s->value);
        P.PyGILState_Release(pc.gil);
    }
    memset(s->magic, 0, STATE_MAGIC_SIZE);
    free(s);
    *FMUstate = NULL;
    return fmi2OK;
}

/* The serialized form: STATE_MAGIC, one byte of the FMI state, the slave's bytes. */
static PyObject *state_bytes(Instance *c, StateCopy *s, Outcome *outcome) {
    P.Py_IncRef(s->value);
    PyObject *items[] = {s->value};
    CallInfo ci = {"fmi2SerializeFMUstate", NULL, 0, 0, 0.0, 0.0};
    PyObject *b = call_slave(c, NULL, "_fmu_state_to_bytes", 1, items, &ci, outcome);
    if (b && P.PyBytes_AsString(b) == NULL) {
        P.PyErr_Clear();
        queue_format(c, fmi2Error, "logStatusError", "%s: fmi2SerializeFMUstate: the slave's "
                     "_fmu_state_to_bytes did not return bytes", c->name);
        P.Py_DecRef(b);
        *outcome = CALL_FAILED;
        return NULL;
    }
    return b;
}

static int state_code(int fmu_state) {
    int code = 0;
    while (code < 8 && !(fmu_state & (1 << code))) ++code;
    return code;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    Instance *c = live_instance(comp, "fmi2SerializedFMUstateSize");
    PythonCall pc;
    Outcome outcome;
    StateCopy *s;
    if (!c || !allowed(c, ST_ANY, "fmi2SerializedFMUstateSize")) return fmi2Error;
    if (size == NULL) return refuse(c, "fmi2SerializedFMUstateSize: the size pointer is NULL");
    if ((s = own_state(c, FMUstate, "fmi2SerializedFMUstateSize")) == NULL) return fmi2Error;
    if (!enter_python(c, "fmi2SerializedFMUstateSize", &pc)) return fmi2Error;
    PyObject *b = state_bytes(c, s, &outcome);
    if (b) {
        *size = STATE_MAGIC_SIZE + 1 + (size_t)P.PyBytes_Size(b);
        P.Py_DecRef(b);
    }
    return leave_python(c, &pc, outcome, fmi2OK);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    Instance *c = live_instance(comp, "fmi2SerializeFMUstate");
    PythonCall pc;
    Outcome outcome;
    StateCopy *s;
    if (!c || !allowed(c, ST_ANY, "fmi2SerializeFMUstate")) return fmi2Error;
    if (serializedState == NULL) return refuse(c, "fmi2SerializeFMUstate: the byte array is NULL");
    if ((s = own_state(c, FMUstate, "fmi2SerializeFMUstate")) == NULL) return fmi2Error;
    if (!enter_python(c, "fmi2SerializeFMUstate", &pc)) return fmi2Error;
    PyObject *b = state_bytes(c, s, &outcome);
    if (b) {
        size_t n = (size_t)P.PyBytes_Size(b);
        if (size < STATE_MAGIC_SIZE + 1 + n) {
            queue_format(c, fmi2Error, "logStatusError", "%s: fmi2SerializeFMUstate refused: %zu bytes given, "
                         "%zu needed (fmi2SerializedFMUstateSize)", c->name, size, STATE_MAGIC_SIZE + 1 + n);
            outcome = CALL_REFUSED;
        } else {
            memcpy(serializedState, STATE_MAGIC, STATE_MAGIC_SIZE);
            serializedState[STATE_MAGIC_SIZE] = (fmi2Byte)state_code(s->fmu_state);
            memcpy(serializedState + STATE_MAGIC_SIZE + 1, P.PyBytes_AsString(b), n);
        }
        P.Py_DecRef(b);
    }
    return leave_python(c, &pc, outcome, fmi2OK);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *c = live_instance(comp, "fmi2DeSerializeFMUstate");
    PythonCall pc;
    Outcome outcome;
    int code;
    if (!c || !allowed(c, ST_ANY, "fmi2DeSerializeFMUstate")) return fmi2Error;
    if (serializedState == NULL || FMUstate == NULL)
        return refuse(c, "fmi2DeSerializeFMUstate: the byte array or the state pointer is NULL");
    if (size < STATE_MAGIC_SIZE + 1 || memcmp(serializedState, STATE_MAGIC, STATE_MAGIC_SIZE) != 0)
        return refuse(c, "fmi2DeSerializeFMUstate: the %zu bytes are not a serialized state of this FMU", size);
    code = (unsigned char)serializedState[STATE_MAGIC_SIZE];
    if (code > 5) return refuse(c, "fmi2DeSerializeFMUstate: the serialized state is corrupted (state code %d)", code);
    if (!enter_python(c, "fmi2DeSerializeFMUstate", &pc)) return fmi2Error;
    PyObject *items[] = {P.PyBytes_FromStringAndSize(serializedState + STATE_MAGIC_SIZE + 1,
                                                     (Py_ssize_t)(size - STATE_MAGIC_SIZE - 1))};
    CallInfo ci = {"fmi2DeSerializeFMUstate", NULL, 0, 0, 0.0, 0.0};
    PyObject *value = call_slave(c, NULL, "_fmu_state_from_bytes", 1, items, &ci, &outcome);
    if (value) {
        StateCopy *s = new_state(c, value, 1 << code);
        if (!s) {
            P.Py_DecRef(value);
            queue_format(c, fmi2Error, "logStatusError", "%s: fmi2DeSerializeFMUstate: out of memory", c->name);
            outcome = CALL_REFUSED;
        } else {
            *FMUstate = s;
        }
    }
    /* a state that cannot be read is the host's bad input, not a failure of the instance */
    if (outcome == CALL_FAILED) outcome = CALL_REFUSED;
    return leave_python(c, &pc, outcome, fmi2OK);
}

/* ------------------------------------------------------------------ FMI: not supported */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    Instance *c = live_instance(comp, "fmi2GetDirectionalDerivative");
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    if (!c) return fmi2Error;
    return refuse(c, "fmi2GetDirectionalDerivative is not supported (providesDirectionalDerivative is false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    Instance *c = live_instance(comp, "fmi2SetRealInputDerivatives");
    (void)vr; (void)nvr; (void)order; (void)value;
    if (!c) return fmi2Error;
    return refuse(c, "fmi2SetRealInputDerivatives is not supported (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    Instance *c = live_instance(comp, "fmi2GetRealOutputDerivatives");
    (void)vr; (void)nvr; (void)order; (void)value;
    if (!c) return fmi2Error;
    return refuse(c, "fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    Instance *c = live_instance(comp, "fmi2CancelStep");
    if (!c) return fmi2Error;
    return refuse(c, "fmi2CancelStep: no asynchronous step is in progress (steps are synchronous)");
}

/* ------------------------------------------------------------------ FMI: stepping */

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = live_instance(comp, "fmi2DoStep");
    PythonCall pc;
    Outcome outcome;
    fmi2Status status = fmi2OK;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c || !allowed(c, ST_STEP_COMPLETE, "fmi2DoStep")) return fmi2Error;
    if (!isfinite(currentCommunicationPoint) || !isfinite(communicationStepSize) || !(communicationStepSize > 0.0))
        return refuse(c, "fmi2DoStep(currentCommunicationPoint=%g, communicationStepSize=%g) refused: the time must "
                      "be finite and the step size finite and positive", currentCommunicationPoint,
                      communicationStepSize);
    CallInfo ci = {"fmi2DoStep", NULL, 0, 1, currentCommunicationPoint, communicationStepSize};
    PyObject *r;
    Direct *d = &c->direct;
    if (d->enabled) {  /* one call: the inputs set into the copies in, the outputs out */
        if (!take_gil(c, "fmi2DoStep", &pc)) return fmi2Error;
        d->out_known = 0;
        int hooked = direct_hook_step(c, currentCommunicationPoint, communicationStepSize, &ci, &r, &outcome);
        if (!hooked) {
            direct_disarm(c, d->declined);
            PyObject *items[] = {P.PyFloat_FromDouble(currentCommunicationPoint),
                                 P.PyFloat_FromDouble(communicationStepSize),
                                 d->in_dirty ? float_list(d->in, d->n_in) : (P.Py_IncRef(PY_NONE), PY_NONE)};
            r = call_slave(c, name_fmi_step, "fmi_step", 3, items, &ci, &outcome);
            if (outcome != CALL_FAILED) d->in_dirty = 0;  /* fmi_step sets the inputs before anything else */
        }
        if (r && (P.PyType_GetFlags(Py_TYPE(r)) & Py_TPFLAGS_LIST_SUBCLASS)) {
            outcome = store_values(c, T_REAL, r, d->out, d->n_out, &ci);
            d->out_known = outcome == CALL_OK;
            if (!hooked && d->out_known) direct_arm(c, communicationStepSize);
            P.Py_DecRef(r);
            r = NULL;
        } else if (r && P.PyObject_IsTrue(r) != 0) {
            P.PyErr_Clear();
            queue_format(c, fmi2Error, "logStatusError", "%s: fmi2DoStep: the slave's fmi_step returned neither "
                         "its outputs nor False", c->name);
            outcome = CALL_FAILED;
            P.Py_DecRef(r);
            r = NULL;
        }
    } else {
        if (!enter_python(c, "fmi2DoStep", &pc)) return fmi2Error;
        PyObject *items[] = {P.PyFloat_FromDouble(currentCommunicationPoint),
                             P.PyFloat_FromDouble(communicationStepSize)};
        r = call_slave(c, name_do_step, "do_step", 2, items, &ci, &outcome);
    }
    if (r) {  /* do_step's bool, or fmi_step's False */
        int ok = P.PyObject_IsTrue(r);
        if (ok < 0) {
            outcome = python_error(c, &ci);
        } else if (!ok) {
            status = fmi2Discard;
        }
        P.Py_DecRef(r);
    }
    status = leave_python(c, &pc, outcome, status);
    if (outcome == CALL_OK) {
        if (status == fmi2Discard) {
            c->state = ST_STEP_FAILED;
        } else {
            c->last_successful_time = currentCommunicationPoint + communicationStepSize;
        }
    }
    return status;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    Instance *c = live_instance(comp, "fmi2GetStatus");
    (void)value;
    if (!c || !allowed(c, MASK_STATUS, "fmi2GetStatus")) return fmi2Error;
    return refuse(c, "fmi2GetStatus(%d): no asynchronous step, no pending status", (int)s);
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = live_instance(comp, "fmi2GetRealStatus");
    if (!c || !allowed(c, MASK_STATUS, "fmi2GetRealStatus")) return fmi2Error;
    if (s != fmi2LastSuccessfulTime || value == NULL)
        return refuse(c, "fmi2GetRealStatus(%d): only fmi2LastSuccessfulTime, with a value pointer", (int)s);
    *value = c->last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    Instance *c = live_instance(comp, "fmi2GetIntegerStatus");
    (void)value;
    if (!c || !allowed(c, MASK_STATUS, "fmi2GetIntegerStatus")) return fmi2Error;
    return refuse(c, "fmi2GetIntegerStatus(%d): no integer status is defined", (int)s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *c = live_instance(comp, "fmi2GetBooleanStatus");
    if (!c || !allowed(c, MASK_STATUS, "fmi2GetBooleanStatus")) return fmi2Error;
    if (s != fmi2Terminated || value == NULL)
        return refuse(c, "fmi2GetBooleanStatus(%d): only fmi2Terminated, with a value pointer", (int)s);
    *value = c->state == ST_STEP_FAILED ? fmi2True : fmi2False;  /* after a discard the slave cannot go on */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    Instance *c = live_instance(comp, "fmi2GetStringStatus");
    (void)value;
    if (!c || !allowed(c, MASK_STATUS, "fmi2GetStringStatus")) return fmi2Error;
    return refuse(c, "fmi2GetStringStatus(%d): no pending status", (int)s);
}
