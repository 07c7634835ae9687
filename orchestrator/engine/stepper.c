/* The master's communication step in C: the FMI calls of one step of every instance,
 * without a Python-level call per FMI function (see stepper.py).
 *
 * Each instance's plan holds its fmi2SetReal, fmi2DoStep and fmi2GetReal, its instance
 * handle, the value references and buffers of its inputs and outputs, and the indices in Y
 * (the flat vector of all outputs, into which the outputs are written) that its inputs are
 * gathered from. The functions return -1, or at the first call whose status is above
 * fmi2Warning 3 * instance + call (call 0: fmi2SetReal, 1: fmi2DoStep, 2: fmi2GetReal) with
 * the status in *status. No Python API is used: the FMUs take the interpreter's lock
 * themselves. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define FMI2_WARNING 1

typedef int (*set_real_f)(void *, const unsigned int *, size_t, const double *);
typedef int (*do_step_f)(void *, double, double, int);
typedef int (*get_real_f)(void *, const unsigned int *, size_t, double *);

typedef struct {
    void *component;
    set_real_f set_real;
    do_step_f do_step;
    get_real_f get_real;
    const unsigned int *in_vr;
    size_t n_in;
    double *in_val;
    const intptr_t *gather;
    const unsigned int *out_vr;
    size_t n_out;
    double *out_val;
} Plan;

static int set_inputs(const Plan *p, const double *Y, int i, int *status) {
    if (!p->n_in) return -1;
    for (size_t k = 0; k < p->n_in; k++) p->in_val[k] = Y[p->gather[k]];
    int s = p->set_real(p->component, p->in_vr, p->n_in, p->in_val);
    if (s > FMI2_WARNING) { *status = s; return 3 * i; }
    return -1;
}

static int do_step(const Plan *p, double t, double h, int i, int *status) {
    int s = p->do_step(p->component, t, h, 1);
    if (s > FMI2_WARNING) { *status = s; return 3 * i + 1; }
    return -1;
}

static int get_outputs(const Plan *p, int i, int *status) {
    int s = p->get_real(p->component, p->out_vr, p->n_out, p->out_val);
    if (s > FMI2_WARNING) { *status = s; return 3 * i + 2; }
    return -1;
}

/* Gauss-Seidel: each instance in order gathers its inputs (seeing the outputs of the
 * instances before it at t + h), steps, and writes its outputs. */
int auv_step_gauss_seidel(const Plan *plan, int n, const double *Y, double t, double h, int *status) {
    for (int i = 0; i < n; i++) {
        int failed;
        if ((failed = set_inputs(&plan[i], Y, i, status)) >= 0) return failed;
        if ((failed = do_step(&plan[i], t, h, i, status)) >= 0) return failed;
        if ((failed = get_outputs(&plan[i], i, status)) >= 0) return failed;
    }
    return -1;
}

/* Jacobi: every input from the outputs at t first, then every step, then every output. */
int auv_step_jacobi(const Plan *plan, int n, const double *Y, double t, double h, int *status) {
    int failed;
    for (int i = 0; i < n; i++)
        if ((failed = set_inputs(&plan[i], Y, i, status)) >= 0) return failed;
    for (int i = 0; i < n; i++)
        if ((failed = do_step(&plan[i], t, h, i, status)) >= 0) return failed;
    for (int i = 0; i < n; i++)
        if ((failed = get_outputs(&plan[i], i, status)) >= 0) return failed;
    return -1;
}

/* Steps first .. first + count - 1 (t_n = t0 + n h) with Gauss-Seidel (jacobi 0) or Jacobi,
 * the outputs into Y, which is row + 1: row is [time, Y] (n_row doubles). After the step
 * of every step index n with (n + 1) % record_every == 0 the row, with the time
 * t0 + (n + 1) h, is copied into rows (consecutive rows of n_row doubles, at most
 * max_rows). Stops at the first failed call (*failed = 3 * instance + call, *status) or
 * after a step with a non-finite output (*failed = -2; that step is not counted).
 * Returns the number of steps done; *recorded the rows copied. */
long auv_run(const Plan *plan, int n, double *row, size_t n_row, int jacobi, double t0, double h, long first,
             long count, long record_every, double *rows, long max_rows, long *recorded, int *failed,
             int *status) {
    const double *Y = row + 1;
    long done = 0;
    *recorded = 0;
    *failed = -1;
    for (long k = first; k < first + count; k++) {
        double t = t0 + (double)k * h;
        int f = jacobi ? auv_step_jacobi(plan, n, Y, t, h, status) : auv_step_gauss_seidel(plan, n, Y, t, h, status);
        if (f >= 0) { *failed = f; return done; }
        for (size_t i = 1; i < n_row; i++)
            if (!isfinite(row[i])) { *failed = -2; return done; }
        done++;
        if ((k + 1) % record_every == 0 && *recorded < max_rows) {
            row[0] = t0 + (double)(k + 1) * h;
            memcpy(rows + (size_t)*recorded * n_row, row, n_row * sizeof *row);
            ++*recorded;
        }
    }
    return done;
}
