/* Fused soft value iteration + SVF propagation in exponential space (inference only; see fused_vi.py).
 *
 * With deterministic 3x3 moves and a state reward, the soft Bellman backup is linear in Z = exp(U), U = V / tau:
 *     Z^k(s) = g(s) B^k(s),   g = exp(r / tau),   B^k(s) = sum_{s' in N(s)} Z^{k+1}(s')  (3x3 box sum, 0 off-grid)
 *     pi^k(a | s) = Z^{k+1}(T(s, a)) / B^k(s)
 * and, because the 3x3 neighbourhood is symmetric, the SVF step is a box sum as well:
 *     P^{k+1}(s') = Z^{k+1}(s') A^k(s'),   A^k = box(R^k),   R^k = P^k / B^k.
 * R needs no division: R^{k+1} = P^{k+1} / B^{k+1} = g A^k (Z^{k+1} / B^{k+1} = g). So a step is two box sums and
 * a few multiplies per cell: no exp, no log, no division, no 9-action tensor.
 *
 * Scaling: stored Z^k = true Z^k * c_k with c_k = 1 / (sum of stored Z^{k+1}) (pi and the SVF are invariant to
 * a per-step factor; R^{k+1} = g c_{k+1} A^k then; the log factors add up to V^0). Computed in double, with
 * subnormals flushed to zero. The result is exact to double rounding unless some on-grid Z underflows to 0,
 * i.e. the values of one step spread over more than ~700 tau. That is not harmless (an underflowed value can
 * overtake the others in later steps: a goal-miss path that is cheaper than the way to the goal), so the call
 * then returns 1 and the caller runs the log-space implementation. The shipped model's frames spread over ~250
 * at tau = 1.
 *
 * Layout: "padded" planes are (h + 2) x (w + 2) doubles with a zero border, cell (i, j) at (i + 1) (w + 2) + j + 1;
 * "planes" are h x w. The hot loops are compiled for AVX-512, AVX2 and the baseline ISA (picked at load time).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stddef.h>
#include <string.h>
#if defined(__SSE2__)
#include <xmmintrin.h>
#endif

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define HOT __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define HOT
#endif

/* Four doubles as one value (GCC / clang vector extensions): the backup's sum and zero count are reductions,
 * which the auto-vectoriser leaves scalar without fast-math; written on vectors they compile to the widest unit
 * of each target_clones variant (two SSE2 registers in the baseline). Unaligned 8-byte access. */
typedef double vec4 __attribute__((vector_size(32), aligned(8)));
typedef long long mask4 __attribute__((vector_size(32), aligned(8)));

/* row_tmp ((h + 2) x w) = horizontal 3-sums of every row of src_padded */
HOT static void row_sums(const double *restrict src_padded, double *restrict row_tmp, int h, int w) {
    const int pw = w + 2;
    for (int i = 0; i < h + 2; ++i) {
        const double *restrict row = src_padded + (size_t)i * pw;
        double *restrict out = row_tmp + (size_t)i * w;
        for (int j = 0; j < w; ++j) out[j] = row[j] + row[j + 1] + row[j + 2];
    }
}

/* One backward step after row_sums(Z^{k+1}): Z^k = gain * (vertical 3-sums = B^k) * scale into the padded z_out.
 * Returns the sum of Z^k (the next step's normaliser: it costs log(h w) of the double range, a max would not,
 * but it is one add) and adds the number of cells where Z^k underflowed to 0 to *zeros. */
HOT static double backup(const double *restrict row_tmp, const double *restrict gain, double scale,
                         double *restrict z_out_padded, int h, int w, double *zeros) {
    vec4 total4 = {0.0, 0.0, 0.0, 0.0};
    mask4 zeros4 = {0, 0, 0, 0};  /* comparison masks: -1 per zero */
    const vec4 zero4 = {0.0, 0.0, 0.0, 0.0};
    double total = 0.0, zero_total = 0.0;
    for (int i = 0; i < h; ++i) {
        const double *restrict a = row_tmp + (size_t)i * w;
        const double *restrict g = gain + (size_t)i * w;
        double *restrict z = z_out_padded + (size_t)(i + 1) * (w + 2) + 1;
        int j = 0;
        for (; j + 4 <= w; j += 4) {
            const vec4 sum = *(const vec4 *)(a + j) + *(const vec4 *)(a + j + w) + *(const vec4 *)(a + j + 2 * w);
            const vec4 v = *(const vec4 *)(g + j) * sum * scale;
            *(vec4 *)(z + j) = v;
            total4 += v;
            zeros4 += v == zero4;
        }
        for (; j < w; ++j) {
            z[j] = g[j] * (a[j] + a[j + w] + a[j + 2 * w]) * scale;
            total += z[j];
            zero_total += z[j] == 0.0;
        }
    }
    for (int u = 0; u < 4; ++u) {
        total += total4[u];
        zero_total -= (double)zeros4[u];
    }
    *zeros += zero_total;
    return total;
}

/* One forward step after row_sums(R^k): A = vertical 3-sums; P^{k+1} = Z^{k+1} * A -> svf_out (float32);
 * R^{k+1} = gain * scale_next * A into ratio_padded (skipped when gain is NULL: the last step).
 * Returns the total mass of P^{k+1}. */
HOT static double advance(const double *restrict row_tmp, const double *restrict z_next_padded,
                          const double *restrict gain, double scale_next, double *restrict ratio_padded,
                          float *restrict svf_out, int h, int w) {
    double total = 0.0;
    for (int i = 0; i < h; ++i) {
        const double *restrict a = row_tmp + (size_t)i * w;
        const size_t row = (size_t)(i + 1) * (w + 2) + 1;
        const double *restrict z = z_next_padded + row;
        float *restrict out = svf_out + (size_t)i * w;
        if (gain != NULL) {
            const double *restrict g = gain + (size_t)i * w;
            double *restrict ratio = ratio_padded + row;
            for (int j = 0; j < w; ++j) {
                const double arrived = a[j] + a[j + w] + a[j + 2 * w];
                out[j] = (float)(z[j] * arrived);
                ratio[j] = g[j] * scale_next * arrived;
            }
        } else {
            for (int j = 0; j < w; ++j) {
                const double p = z[j] * (a[j] + a[j + w] + a[j + 2 * w]);
                out[j] = (float)p;
                total += p;
            }
        }
    }
    return total;
}

size_t vtt_soft_vi_scratch_doubles(int h, int w, int horizon) {
    const size_t plane = (size_t)h * w, padded = (size_t)(h + 2) * (w + 2);
    /* Z^0..Z^K padded, gain, row sums, R padded, the K scales c_k */
    return (size_t)(horizon + 1) * padded + plane + (size_t)(h + 2) * w + padded + (size_t)horizon;
}

/* One sample. reward, goal: h x w float32; svf_out: horizon x h x w; value_out: h x w or NULL.
 * Returns 0, 1 when an underflow makes the result unusable (fall back), 2 for a non-finite reward. */
static int one_sample(const float *reward, const float *goal, long long start_row, long long start_col,
                      int h, int w, int horizon, double goal_miss_value, double temperature,
                      float *svf_out, float *value_out, double *scratch) {
    const size_t plane = (size_t)h * w, padded = (size_t)(h + 2) * (w + 2);
    const int pw = w + 2;
    double *z = scratch;                                  /* (K + 1) padded planes: stored Z^k at z + k * padded */
    double *gain = z + (size_t)(horizon + 1) * padded;    /* exp((r - max r) / tau) */
    double *row_tmp = gain + plane;
    double *ratio = row_tmp + (size_t)(h + 2) * w;        /* padded R^k */
    double *scale = ratio + padded;                       /* c_k: stored Z^k = gain * box(stored Z^{k+1}) * c_k */
    const double inv_tau = 1.0 / temperature;

    /* exp of values relative to their maximum, so a low temperature cannot underflow the best cell */
    double reward_max = -HUGE_VAL, goal_max = 0.0;
    for (size_t c = 0; c < plane; ++c) {
        if ((double)reward[c] > reward_max) reward_max = (double)reward[c];
        if ((double)goal[c] > goal_max) goal_max = (double)goal[c];
    }
    if (!isfinite(reward_max)) return 2;
    double zeros = 0.0;  /* on-grid Z (or gain) values that underflowed to 0: any one makes the result unusable */
    for (size_t c = 0; c < plane; ++c) {
        gain[c] = exp(((double)reward[c] - reward_max) * inv_tau);
        zeros += gain[c] == 0.0;
    }

    /* terminal U^K = goal_miss * (1 - goal) / tau, stored as exp(U^K - max U^K). The borders of the Z planes are
     * never written: they are zero from the caller's zero-filled scratch */
    const double terminal_max = goal_miss_value * (1.0 - goal_max) * inv_tau;
    const double off_goal = exp(goal_miss_value * inv_tau - terminal_max);  /* goal == 0: one exp, not h * w */
    double *zk = z + (size_t)horizon * padded;
    for (int i = 0; i < h; ++i)
        for (int j = 0; j < w; ++j) {
            const double g = (double)goal[i * w + j];
            const double v = g == 0.0 ? off_goal
                           : g == goal_max ? 1.0
                           : exp(goal_miss_value * (1.0 - g) * inv_tau - terminal_max);
            zk[(i + 1) * pw + j + 1] = v;
            zeros += v == 0.0;
        }

    /* backward; log_scale = log(true Z^k / stored Z^k) - (K - k) max r / tau, accumulated for V^0 */
    double log_scale = terminal_max, last_sum = 1.0;
    for (int k = horizon - 1; k >= 0; --k) {
        row_sums(z + (size_t)(k + 1) * padded, row_tmp, h, w);
        scale[k] = 1.0 / last_sum;
        const double sum = backup(row_tmp, gain, scale[k], z + (size_t)k * padded, h, w, &zeros);
        if (zeros > 0.0 || !(sum > 0.0) || !isfinite(sum)) return 1;
        log_scale += log(last_sum) + reward_max * inv_tau;
        last_sum = sum;
    }
    if (value_out != NULL)  /* V^0 = tau (log stored Z^0 + log_scale); Z^0 > 0 everywhere (checked above) */
        for (int i = 0; i < h; ++i)
            for (int j = 0; j < w; ++j)
                value_out[i * w + j] = (float)(temperature * (log(z[(i + 1) * pw + j + 1]) + log_scale));

    /* forward from P^0 = one-hot(start): R^0 = P^0 / B^0 = gain c_0 / Z^0 at the start cell, 0 elsewhere */
    memset(ratio, 0, padded * sizeof(double));
    const size_t start = (size_t)(start_row + 1) * pw + (size_t)start_col + 1;
    ratio[start] = gain[start_row * w + start_col] * scale[0] / z[start];
    double total = 0.0;
    for (int k = 0; k < horizon; ++k) {
        const int last = k + 1 == horizon;
        row_sums(ratio, row_tmp, h, w);
        total = advance(row_tmp, z + (size_t)(k + 1) * padded, last ? NULL : gain, last ? 0.0 : scale[k + 1],
                        ratio, svf_out + (size_t)k * plane, h, w);
    }
    return fabs(total - 1.0) < 1e-6 ? 0 : 1;  /* mass is conserved (a cheap end-to-end check of the above) */
}

/* Batched entry point. reward, goal: [B, h, w] float32 (contiguous); start_cells: [B, 2] int64 (row, col) on
 * the grid; svf_out: [B, K, h, w]; value_out: [B, h, w] or NULL (not computed: saves h w logs); scratch:
 * vtt_soft_vi_scratch_doubles(h, w, K) doubles, zero-filled when allocated and then reused as is (the kernel
 * keeps the padding borders at zero). Returns 0 on success, 1 on underflow (outputs unusable), 2 on bad
 * arguments. */
int vtt_soft_vi_svf(int batch, int h, int w, int horizon, const float *reward, const float *goal,
                    const long long *start_cells, double goal_miss_value, double temperature, float *svf_out,
                    float *value_out, double *scratch) {
    if (batch < 1 || h < 1 || w < 1 || horizon < 1 || !(temperature > 0.0)) return 2;
    const size_t plane = (size_t)h * w;
#if defined(__SSE2__)
    /* flush subnormals to zero: x86 arithmetic on them takes a microcode path ~100x slower; a value that small
     * counts as an underflow (see above) */
    const unsigned int saved_csr = _mm_getcsr();
    _mm_setcsr(saved_csr | 0x8040);  /* FTZ | DAZ */
#endif
    int status = 0;
    for (int b = 0; b < batch && status == 0; ++b) {
        const long long row = start_cells[2 * b], col = start_cells[2 * b + 1];
        if (row < 0 || row >= h || col < 0 || col >= w) {
            status = 2;
            break;
        }
        status = one_sample(reward + b * plane, goal + b * plane, row, col, h, w, horizon, goal_miss_value,
                            temperature, svf_out + (size_t)b * horizon * plane,
                            value_out != NULL ? value_out + b * plane : NULL, scratch);
    }
#if defined(__SSE2__)
    _mm_setcsr(saved_csr);
#endif
    return status;
}

/* An importable (empty) module, so that the build treats the library as a regular extension; the functions
 * above are called through ctypes (vtt_ros/model/fused_vi.py). */
static struct PyModuleDef kernel_module = {PyModuleDef_HEAD_INIT, "_soft_vi_kernel",
                                           "Fused soft VI + SVF kernel (called through ctypes).", -1, NULL,
                                           NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__soft_vi_kernel(void) { return PyModule_Create(&kernel_module); }
