/*
 * A minimal FMI 2.0 co-simulation host in C, for the tests: it loads FMUs (extracted
 * folders) with dlopen, couples them Gauss-Seidel at a fixed step and prints every
 * output after each step (%.17g, so that a comparison can be bit for bit); or it runs one
 * misuse probe against one FMU.
 *
 *   c_host run PLAN       a plan file of lines (tokens separated by blanks):
 *       uri triple|single|localhost   the resource URI form: file:///p, file:/p, file://localhost/p
 *       steps N
 *       step H
 *       fmu LABEL FOLDER MODEL_IDENTIFIER GUID     (stepped in this order)
 *       real LABEL VR VALUE            a Real parameter, set before initialisation
 *       out LABEL VR                   an output to record
 *       connect SRC_LABEL SRC_VR DST_LABEL DST_VR
 *       table LABEL VR                 an input given per step by the "row" lines, in order
 *       row V1 V2 ...                  the table values of one step (N + 1 rows, from t = 0)
 *   c_host probe NAME FOLDER MODEL_IDENTIFIER GUID
 *
 * Output of "run": one line "n t y1 y2 ..." per communication point; the exit code is 0
 * if every call returned fmi2OK or fmi2Warning and the FMUs were freed and unloaded.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_FMUS 8
#define MAX_VARS 256

typedef struct {
    char label[64], folder[4096], id[256], guid[128];
    void *lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2TerminateTYPE *terminate;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2DoStepTYPE *do_step;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    fmi2ResetTYPE *reset;
    int n_out, n_in, n_table, n_par;
    fmi2ValueReference out_vr[MAX_VARS], in_vr[MAX_VARS], table_vr[MAX_VARS], par_vr[MAX_VARS];
    int in_src_fmu[MAX_VARS], in_src_pos[MAX_VARS], table_col[MAX_VARS];
    double out[MAX_VARS], par[MAX_VARS];
} Fmu;

static Fmu fmus[MAX_FMUS];
static int n_fmus = 0, failures = 0;
static char uri_form[32] = "triple";

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    char text[8192];
    va_list args;
    (void)env;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    fprintf(stderr, "[status %d] %s (%s): %s\n", (int)status, name ? name : "?", category ? category : "?", text);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void check(fmi2Status status, const char *call, const Fmu *f) {
    if (status > fmi2Warning) {
        fprintf(stderr, "%s of %s returned status %d\n", call, f->label, (int)status);
        failures++;
    }
}

static int encode_path(const char *path, char *out, size_t size) {
    static const char keep[] = "-._~/";
    size_t n = 0;
    for (const unsigned char *p = (const unsigned char *)path; *p; ++p) {
        int plain = (*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9') ||
                    strchr(keep, *p) != NULL;
        if (n + 4 >= size) return 0;
        n += plain ? (size_t)snprintf(out + n, size - n, "%c", *p) : (size_t)snprintf(out + n, size - n, "%%%02X", *p);
    }
    return 1;
}

static void resource_uri(const Fmu *f, char *uri, size_t size) {
    char path[8192], encoded[16384];
    snprintf(path, sizeof path, "%s/resources", f->folder);
    if (!encode_path(path, encoded, sizeof encoded)) encoded[0] = '\0';
    if (strcmp(uri_form, "single") == 0) snprintf(uri, size, "file:%s", encoded);
    else if (strcmp(uri_form, "localhost") == 0) snprintf(uri, size, "file://localhost%s", encoded);
    else snprintf(uri, size, "file://%s", encoded);
}

#define LOAD(f, field, name) \
    if ((*(void **)&(f)->field = dlsym((f)->lib, name)) == NULL) { \
        fprintf(stderr, "%s: no symbol %s\n", (f)->label, name); return 0; }

static int load(Fmu *f) {
    char path[8192];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", f->folder, f->id);
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        fprintf(stderr, "cannot load %s: %s\n", path, dlerror());
        return 0;
    }
    LOAD(f, instantiate, "fmi2Instantiate") LOAD(f, free_instance, "fmi2FreeInstance")
    LOAD(f, setup, "fmi2SetupExperiment") LOAD(f, enter_init, "fmi2EnterInitializationMode")
    LOAD(f, exit_init, "fmi2ExitInitializationMode") LOAD(f, terminate, "fmi2Terminate")
    LOAD(f, get_real, "fmi2GetReal") LOAD(f, set_real, "fmi2SetReal") LOAD(f, get_integer, "fmi2GetInteger")
    LOAD(f, do_step, "fmi2DoStep") LOAD(f, get_state, "fmi2GetFMUstate") LOAD(f, set_state, "fmi2SetFMUstate")
    LOAD(f, free_state, "fmi2FreeFMUstate") LOAD(f, deserialize, "fmi2DeSerializeFMUstate")
    LOAD(f, reset, "fmi2Reset")
    return 1;
}

static int find_fmu(const char *label) {
    for (int i = 0; i < n_fmus; ++i)
        if (strcmp(fmus[i].label, label) == 0) return i;
    fprintf(stderr, "unknown FMU label %s\n", label);
    exit(2);
}

static int out_position(const Fmu *f, fmi2ValueReference vr) {
    for (int i = 0; i < f->n_out; ++i)
        if (f->out_vr[i] == vr) return i;
    fprintf(stderr, "%s: vr %u is not a recorded output\n", f->label, vr);
    exit(2);
}

static double *table = NULL;
static int table_rows = 0, table_cols = 0;

static void set_inputs(Fmu *f, int row) {
    double values[MAX_VARS];
    for (int i = 0; i < f->n_in; ++i) values[i] = fmus[f->in_src_fmu[i]].out[f->in_src_pos[i]];
    if (f->n_in) check(f->set_real(f->c, f->in_vr, (size_t)f->n_in, values), "fmi2SetReal", f);
    for (int i = 0; i < f->n_table; ++i) values[i] = table[(size_t)row * (size_t)table_cols + (size_t)f->table_col[i]];
    if (f->n_table) check(f->set_real(f->c, f->table_vr, (size_t)f->n_table, values), "fmi2SetReal", f);
}

static void get_outputs(Fmu *f) {
    if (f->n_out) check(f->get_real(f->c, f->out_vr, (size_t)f->n_out, f->out), "fmi2GetReal", f);
}

static void print_row(int n, double t) {
    printf("%d %.17g", n, t);
    for (int k = 0; k < n_fmus; ++k)
        for (int i = 0; i < fmus[k].n_out; ++i) printf(" %.17g", fmus[k].out[i]);
    printf("\n");
}

static int run(const char *plan) {
    FILE *in = fopen(plan, "r");
    char word[64];
    int steps = 0;
    double h = 0.01;
    if (!in) {
        fprintf(stderr, "cannot open %s\n", plan);
        return 2;
    }
    while (fscanf(in, "%63s", word) == 1) {
        if (strcmp(word, "uri") == 0) {
            if (fscanf(in, "%31s", uri_form) != 1) return 2;
        } else if (strcmp(word, "steps") == 0) {
            if (fscanf(in, "%d", &steps) != 1) return 2;
        } else if (strcmp(word, "step") == 0) {
            if (fscanf(in, "%lf", &h) != 1) return 2;
        } else if (strcmp(word, "fmu") == 0) {
            Fmu *f = &fmus[n_fmus++];
            if (fscanf(in, "%63s %4095s %255s %127s", f->label, f->folder, f->id, f->guid) != 4) return 2;
        } else if (strcmp(word, "real") == 0) {
            char label[64];
            Fmu *f;
            unsigned vr;
            double v;
            if (fscanf(in, "%63s %u %lf", label, &vr, &v) != 3) return 2;
            f = &fmus[find_fmu(label)];
            f->par_vr[f->n_par] = vr;
            f->par[f->n_par++] = v;
        } else if (strcmp(word, "out") == 0) {
            char label[64];
            unsigned vr;
            if (fscanf(in, "%63s %u", label, &vr) != 2) return 2;
            Fmu *f = &fmus[find_fmu(label)];
            f->out_vr[f->n_out++] = vr;
        } else if (strcmp(word, "connect") == 0) {
            char src[64], dst[64];
            unsigned svr, dvr;
            if (fscanf(in, "%63s %u %63s %u", src, &svr, dst, &dvr) != 4) return 2;
            Fmu *f = &fmus[find_fmu(dst)];
            int s = find_fmu(src);
            f->in_vr[f->n_in] = dvr;
            f->in_src_fmu[f->n_in] = s;
            f->in_src_pos[f->n_in++] = out_position(&fmus[s], svr);
        } else if (strcmp(word, "table") == 0) {
            char label[64];
            unsigned vr;
            if (fscanf(in, "%63s %u", label, &vr) != 2) return 2;
            Fmu *f = &fmus[find_fmu(label)];
            f->table_vr[f->n_table] = vr;
            f->table_col[f->n_table++] = table_cols++;
        } else if (strcmp(word, "row") == 0) {
            table = realloc(table, (size_t)(table_rows + 1) * (size_t)(table_cols ? table_cols : 1) * sizeof *table);
            for (int k = 0; k < table_cols; ++k)
                if (fscanf(in, "%lf", &table[(size_t)table_rows * (size_t)table_cols + (size_t)k]) != 1) return 2;
            table_rows++;
        } else {
            fprintf(stderr, "unknown plan line: %s\n", word);
            return 2;
        }
    }
    fclose(in);
    if (table_cols && table_rows < steps + 1) {
        fprintf(stderr, "the table has %d rows for %d steps\n", table_rows, steps);
        return 2;
    }
    for (int k = 0; k < n_fmus; ++k) {
        Fmu *f = &fmus[k];
        char uri[20000];
        if (!load(f)) return 1;
        resource_uri(f, uri, sizeof uri);
        f->c = f->instantiate(f->label, fmi2CoSimulation, f->guid, uri, &callbacks, fmi2False, fmi2False);
        if (!f->c) {
            fprintf(stderr, "fmi2Instantiate of %s (%s) returned NULL\n", f->label, uri);
            return 1;
        }
        check(f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment", f);
        if (f->n_par) check(f->set_real(f->c, f->par_vr, (size_t)f->n_par, f->par), "fmi2SetReal", f);
        check(f->enter_init(f->c), "fmi2EnterInitializationMode", f);
    }
    for (int k = 0; k < n_fmus; ++k) {  /* initial values in order, as the steps */
        set_inputs(&fmus[k], 0);
        get_outputs(&fmus[k]);
    }
    for (int k = 0; k < n_fmus; ++k) check(fmus[k].exit_init(fmus[k].c), "fmi2ExitInitializationMode", &fmus[k]);
    for (int k = 0; k < n_fmus; ++k) get_outputs(&fmus[k]);
    print_row(0, 0.0);
    for (int n = 0; n < steps && !failures; ++n) {
        double t = n * h;
        for (int k = 0; k < n_fmus; ++k) {
            Fmu *f = &fmus[k];
            set_inputs(f, n);
            check(f->do_step(f->c, t, h, fmi2True), "fmi2DoStep", f);
            get_outputs(f);
        }
        print_row(n + 1, (n + 1) * h);
    }
    for (int k = 0; k < n_fmus; ++k) {
        check(fmus[k].terminate(fmus[k].c), "fmi2Terminate", &fmus[k]);
        fmus[k].free_instance(fmus[k].c);
    }
    for (int k = 0; k < n_fmus; ++k)
        if (dlclose(fmus[k].lib) != 0) {
            fprintf(stderr, "dlclose of %s failed: %s\n", fmus[k].label, dlerror());
            failures++;
        }
    free(table);
    fflush(stdout);
    return failures ? 1 : 0;
}

/* ------------------------------------------------------------------ misuse probes */

static void report(const char *what, int status) { printf("%s %d\n", what, status); }

static fmi2Component instantiate_with(Fmu *f, const char *uri, const char *guid, fmi2Type type) {
    return f->instantiate("probe", type, guid, uri, &callbacks, fmi2False, fmi2False);
}

static int probe(const char *name, Fmu *f) {
    char uri[20000];
    fmi2Component c;
    if (!load(f)) return 1;
    resource_uri(f, uri, sizeof uri);
    if (strcmp(name, "null-resources") == 0) {
        report("instance_null", instantiate_with(f, NULL, f->guid, fmi2CoSimulation) == NULL);
    } else if (strcmp(name, "empty-resources") == 0) {
        report("instance_null", instantiate_with(f, "", f->guid, fmi2CoSimulation) == NULL);
    } else if (strcmp(name, "missing-resources") == 0) {
        report("instance_null", instantiate_with(f, "file:///no/such/folder/resources", f->guid, fmi2CoSimulation) == NULL);
    } else if (strcmp(name, "wrong-guid") == 0) {
        report("instance_null", instantiate_with(f, uri, "{00000000-0000-0000-0000-000000000000}", fmi2CoSimulation) == NULL);
    } else if (strcmp(name, "model-exchange") == 0) {
        report("instance_null", instantiate_with(f, uri, f->guid, fmi2ModelExchange) == NULL);
    } else if (strcmp(name, "null-callbacks") == 0) {
        report("instance_null", f->instantiate("probe", fmi2CoSimulation, f->guid, uri, NULL, fmi2False, fmi2False) == NULL);
    } else if (strcmp(name, "double-free") == 0) {
        c = instantiate_with(f, uri, f->guid, fmi2CoSimulation);
        f->free_instance(c);
        f->free_instance(c);
        report("freed_twice", 1);
    } else if (strcmp(name, "call-after-free") == 0) {
        double v;
        fmi2ValueReference vr = 0;
        c = instantiate_with(f, uri, f->guid, fmi2CoSimulation);
        f->free_instance(c);
        report("get_real", f->get_real(c, &vr, 1, &v));
        report("do_step", f->do_step(c, 0.0, 0.01, fmi2True));
        report("terminate", f->terminate(c));
    } else if (strcmp(name, "bad-vr") == 0) {
        double v[2] = {0.0, 0.0};
        fmi2ValueReference vr[2] = {0, 99999};
        int i;
        c = instantiate_with(f, uri, f->guid, fmi2CoSimulation);
        report("enter", f->enter_init(c));
        report("exit", f->exit_init(c));
        report("get_real", f->get_real(c, vr, 2, v));
        report("set_real", f->set_real(c, vr, 2, v));
        report("get_integer", f->get_integer(c, vr, 1, &i));
        report("do_step", f->do_step(c, 0.0, 0.01, fmi2True));
        report("terminate", f->terminate(c));
        f->free_instance(c);
    } else if (strcmp(name, "corrupt-state") == 0) {
        static const char junk[] = "PyFMI2S\001\002{not json";
        fmi2FMUstate s = NULL;
        c = instantiate_with(f, uri, f->guid, fmi2CoSimulation);
        report("enter", f->enter_init(c));
        report("exit", f->exit_init(c));
        report("deserialize", f->deserialize(c, junk, sizeof junk - 1, &s));
        report("set_foreign", f->set_state(c, (fmi2FMUstate)junk));
        report("do_step", f->do_step(c, 0.0, 0.01, fmi2True));
        report("terminate", f->terminate(c));
        f->free_instance(c);
    } else if (strcmp(name, "step-before-init") == 0) {
        c = instantiate_with(f, uri, f->guid, fmi2CoSimulation);
        report("do_step", f->do_step(c, 0.0, 0.01, fmi2True));
        report("reset", f->reset(c));
        f->free_instance(c);
    } else {
        fprintf(stderr, "unknown probe %s\n", name);
        return 2;
    }
    fflush(stdout);
    return dlclose(f->lib) == 0 ? 0 : 1;
}

int main(int argc, char **argv) {
    if (argc == 3 && strcmp(argv[1], "run") == 0) return run(argv[2]);
    if (argc == 6 && strcmp(argv[1], "probe") == 0) {
        Fmu *f = &fmus[n_fmus++];
        snprintf(f->label, sizeof f->label, "probe");
        snprintf(f->folder, sizeof f->folder, "%s", argv[3]);
        snprintf(f->id, sizeof f->id, "%s", argv[4]);
        snprintf(f->guid, sizeof f->guid, "%s", argv[5]);
        return probe(argv[2], f);
    }
    fprintf(stderr, "usage: c_host run PLAN | c_host probe NAME FOLDER MODEL_IDENTIFIER GUID\n");
    return 2;
}
