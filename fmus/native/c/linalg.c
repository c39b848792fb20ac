/* See linalg.h. */
#include <math.h>
#include <string.h>

#include "linalg.h"

void la_matvec(int rows, int cols, const double *A, const double *x, double *y)
{
    int i, j;
    for (i = 0; i < rows; i++) {
        double acc = 0.0;
        for (j = 0; j < cols; j++) acc += A[i * cols + j] * x[j];
        y[i] = acc;
    }
}

static void matmul(int n, const double *A, const double *B, double *C)
{
    int i, j, k;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            double acc = 0.0;
            for (k = 0; k < n; k++) acc += A[i * n + k] * B[k * n + j];
            C[i * n + j] = acc;
        }
}

void la_expm(int n, const double *M, double *E, double *work)
{
    double *X = work, *T = work + n * n, *P = work + 2 * n * n;
    double norm = 0.0, scale;
    int i, j, k, s = 0;
    for (j = 0; j < n; j++) {
        double col = 0.0;
        for (i = 0; i < n; i++) col += fabs(M[i * n + j]);
        if (col > norm) norm = col;
    }
    while (norm > 0.5) {
        norm *= 0.5;
        s++;
    }
    scale = ldexp(1.0, -s);
    for (i = 0; i < n * n; i++) X[i] = M[i] * scale;
    /* E = I + X + X^2/2! + ... ; ||X||_1 <= 0.5: 0.5^k / k! < 1e-18 for k >= 16 */
    memset(E, 0, sizeof(double) * (size_t)(n * n));
    for (i = 0; i < n; i++) E[i * n + i] = 1.0;
    memcpy(T, E, sizeof(double) * (size_t)(n * n));
    for (k = 1; k <= 18; k++) {
        matmul(n, T, X, P);
        for (i = 0; i < n * n; i++) T[i] = P[i] / (double)k;
        for (i = 0; i < n * n; i++) E[i] += T[i];
    }
    for (k = 0; k < s; k++) {
        matmul(n, E, E, P);
        memcpy(E, P, sizeof(double) * (size_t)(n * n));
    }
}

int la_inverse(int n, const double *A, double *Ainv, double *work)
{
    double *W = work;
    int i, j, k;
    memcpy(W, A, sizeof(double) * (size_t)(n * n));
    memset(Ainv, 0, sizeof(double) * (size_t)(n * n));
    for (i = 0; i < n; i++) Ainv[i * n + i] = 1.0;
    for (k = 0; k < n; k++) {
        int p = k;
        double piv;
        for (i = k + 1; i < n; i++)
            if (fabs(W[i * n + k]) > fabs(W[p * n + k])) p = i;
        if (W[p * n + k] == 0.0) return 1;
        if (p != k) {
            for (j = 0; j < n; j++) {
                double t = W[k * n + j]; W[k * n + j] = W[p * n + j]; W[p * n + j] = t;
                t = Ainv[k * n + j]; Ainv[k * n + j] = Ainv[p * n + j]; Ainv[p * n + j] = t;
            }
        }
        piv = W[k * n + k];
        for (j = 0; j < n; j++) {
            W[k * n + j] /= piv;
            Ainv[k * n + j] /= piv;
        }
        for (i = 0; i < n; i++) {
            double f;
            if (i == k) continue;
            f = W[i * n + k];
            if (f == 0.0) continue;
            for (j = 0; j < n; j++) {
                W[i * n + j] -= f * W[k * n + j];
                Ainv[i * n + j] -= f * Ainv[k * n + j];
            }
        }
    }
    return 0;
}
