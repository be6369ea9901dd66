/*
 * Compiled stepping core of tendonvib's co-simulation master.
 *
 * tv_advance() runs a block of DAQ periods over FMUs that fmpy has instantiated, calling
 * their fmi2SetReal / fmi2DoStep / fmi2GetReal through the function pointers of the loaded
 * binaries. It implements exactly the coupling scheme of tendonvib/cosim/engine.py
 * (FMPyEngine.advance), operation for operation, so both paths give the same numbers:
 *   - FMUs stepped in order; an input fed by an earlier FMU is held at the mean of its output
 *     at t and t + h, and set to the end value before the FMU's outputs are read;
 *   - an input fed by a later FMU is extrapolated to mid-step, 1.5 y(t) - 0.5 y(t - h);
 *   - DAC inputs are held over the period; noise is added per physics step;
 *   - probes are sampled at the start of each period.
 * Built with -ffp-contract=off so that no fused multiply-add changes the rounding.
 */
#include <stddef.h>

typedef int (*set_real_t)(void*, const unsigned int*, size_t, const double*);
typedef int (*get_real_t)(void*, const unsigned int*, size_t, double*);
typedef int (*do_step_t)(void*, double, double, int);

typedef struct {
    void* comp;
    set_real_t set_real;
    get_real_t get_real;
    do_step_t do_step;
    const unsigned int* in_vr;
    const unsigned int* out_vr;
    int n_in, n_out;
    int in_offset, out_offset; /* into the input and output buffers */
    int has_averaged;
} TvUnit;

typedef struct {
    int src_pos, dst, dst_pos, averaged; /* src_pos: output buffer index; dst_pos: input buffer index */
} TvLink;

typedef struct {
    int unit, pos, column; /* pos: input buffer index; column: of the command or noise array */
} TvTerm;

static void set_inputs(int i, const TvUnit* u, int n_links, const TvLink* links, int n_dac, const TvTerm* dac,
                       int n_noise, const TvTerm* noise, const double* prev, const double* old, const double* newv,
                       double* in, const double* command, const double* noise_row, int midpoint) {
    int k;
    for (k = 0; k < n_links; k++) {
        const TvLink* lk = &links[k];
        if (lk->dst != i) continue;
        if (lk->averaged) {
            double nv = newv[lk->src_pos];
            in[lk->dst_pos] = midpoint ? 0.5 * (prev[lk->src_pos] + nv) : nv;
        } else {
            in[lk->dst_pos] = 1.5 * prev[lk->src_pos] - 0.5 * old[lk->src_pos];
        }
    }
    for (k = 0; k < n_dac; k++)
        if (dac[k].unit == i) in[dac[k].pos] = command[dac[k].column];
    if (noise_row)
        for (k = 0; k < n_noise; k++)
            if (noise[k].unit == i) in[noise[k].pos] += noise_row[noise[k].column];
    (void)u;
}

/* Returns 0, or 1 + the index of the FMU whose call failed (its status in *status). */
int tv_advance(int n_units, const TvUnit* units, int n_links, const TvLink* links, int n_dac, const TvTerm* dac,
               int n_noise, const TvTerm* noise, int n_probes, const int* probe_pos, int n_outputs,
               double* prev, double* old, double* newv, double* in, const double* commands, const long long* steps,
               long long n_periods, const double* noise_values, double* samples, long long* step_index, double h,
               int* status) {
    long long k, s, step_in_chunk = 0;
    int i, j;
    for (k = 0; k < n_periods; k++) {
        const double* command = commands + k * n_dac;
        for (j = 0; j < n_probes; j++) samples[k * n_probes + j] = prev[probe_pos[j]];
        for (s = 0; s < steps[k]; s++) {
            double t = (double)(*step_index) * h;
            const double* noise_row = noise_values ? noise_values + step_in_chunk * n_noise : NULL;
            for (i = 0; i < n_units; i++) {
                const TvUnit* u = &units[i];
                int st;
                set_inputs(i, u, n_links, links, n_dac, dac, n_noise, noise, prev, old, newv, in, command, noise_row, 1);
                if (u->n_in && (st = u->set_real(u->comp, u->in_vr, (size_t)u->n_in, in + u->in_offset)) > 1) goto fail;
                if ((st = u->do_step(u->comp, t, h, 1)) > 1) goto fail;
                if (u->has_averaged) {
                    set_inputs(i, u, n_links, links, n_dac, dac, n_noise, noise, prev, old, newv, in, command,
                               noise_row, 0);
                    if ((st = u->set_real(u->comp, u->in_vr, (size_t)u->n_in, in + u->in_offset)) > 1) goto fail;
                }
                if (u->n_out && (st = u->get_real(u->comp, u->out_vr, (size_t)u->n_out, newv + u->out_offset)) > 1)
                    goto fail;
                continue;
            fail:
                *status = st;
                return 1 + i;
            }
            for (j = 0; j < n_outputs; j++) {
                old[j] = prev[j];
                prev[j] = newv[j];
            }
            (*step_index)++;
            step_in_chunk++;
        }
    }
    return 0;
}

/*
 * The floor of the speed benchmark: the plainest C loop over the same FMUs and connections,
 * with no DAQ, no coupling refinements (inputs copied from the last outputs, Jacobi) and a
 * constant command. Returns 0, or 1 + the index of a failed FMU.
 */
int tv_floor(int n_units, const TvUnit* units, int n_links, const TvLink* links, int n_dac, const TvTerm* dac,
             double command, double* prev, double* in, long long n_steps, double h) {
    long long s;
    int i, k;
    for (k = 0; k < n_dac; k++) in[dac[k].pos] = command;
    for (s = 0; s < n_steps; s++) {
        double t = (double)s * h;
        for (k = 0; k < n_links; k++) in[links[k].dst_pos] = prev[links[k].src_pos];
        for (i = 0; i < n_units; i++) {
            const TvUnit* u = &units[i];
            if (u->n_in && u->set_real(u->comp, u->in_vr, (size_t)u->n_in, in + u->in_offset) > 1) return 1 + i;
            if (u->do_step(u->comp, t, h, 1) > 1) return 1 + i;
            if (u->n_out && u->get_real(u->comp, u->out_vr, (size_t)u->n_out, prev + u->out_offset) > 1) return 1 + i;
        }
    }
    return 0;
}
