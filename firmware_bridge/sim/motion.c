#include "motion.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define STANDARD_GRAVITY 9.80665  /* m/s², CGPM 1901 */

void motion_init(motion_t *m)
{
    memset(m, 0, sizeof *m);
    m->live.acc[2] = STANDARD_GRAVITY;
}

int motion_load(motion_t *m, const char *path)
{
    FILE *fp = fopen(path, "r");
    if (!fp) {
        fprintf(stderr, "motion file %s: cannot open\n", path);
        return -1;
    }
    size_t cap = 1024;
    m->points = malloc(cap * sizeof *m->points);
    m->n = 0;
    char line[512];
    int lineno = 0;
    while (fgets(line, sizeof line, fp)) {
        lineno++;
        char *hash = strchr(line, '#');
        if (hash)
            *hash = 0;
        motion_point_t p;
        char extra;
        int k = sscanf(line, "%lf %lf %lf %lf %lf %lf %lf %c", &p.t, &p.gyr[0], &p.gyr[1],
                       &p.gyr[2], &p.acc[0], &p.acc[1], &p.acc[2], &extra);
        if (k <= 0)
            continue;                        /* blank or comment */
        if (k != 7 || (m->n && p.t <= m->points[m->n - 1].t)) {
            fprintf(stderr, "motion file %s:%d: want 't gx gy gz ax ay az' with t increasing\n",
                    path, lineno);
            fclose(fp);
            return -1;
        }
        if (m->n == cap) {
            cap *= 2;
            m->points = realloc(m->points, cap * sizeof *m->points);
        }
        m->points[m->n++] = p;
    }
    fclose(fp);
    if (m->n == 0) {
        fprintf(stderr, "motion file %s: no samples\n", path);
        return -1;
    }
    return 0;
}

void motion_at(const motion_t *m, double t, double gyr[3], double acc[3])
{
    if (m->use_live || m->n == 0) {
        memcpy(gyr, m->live.gyr, sizeof m->live.gyr);
        memcpy(acc, m->live.acc, sizeof m->live.acc);
        return;
    }
    const motion_point_t *p = m->points;
    if (t <= p[0].t || m->n == 1) {
        memcpy(gyr, p[0].gyr, sizeof p[0].gyr);
        memcpy(acc, p[0].acc, sizeof p[0].acc);
        return;
    }
    if (t >= p[m->n - 1].t) {
        memcpy(gyr, p[m->n - 1].gyr, sizeof p[0].gyr);
        memcpy(acc, p[m->n - 1].acc, sizeof p[0].acc);
        return;
    }
    size_t lo = 0, hi = m->n - 1;             /* p[lo].t <= t < p[hi].t */
    while (hi - lo > 1) {
        size_t mid = (lo + hi) / 2;
        if (p[mid].t <= t)
            lo = mid;
        else
            hi = mid;
    }
    double f = (t - p[lo].t) / (p[hi].t - p[lo].t);
    for (int i = 0; i < 3; i++) {
        gyr[i] = p[lo].gyr[i] + f * (p[hi].gyr[i] - p[lo].gyr[i]);
        acc[i] = p[lo].acc[i] + f * (p[hi].acc[i] - p[lo].acc[i]);
    }
}

void motion_set_live(motion_t *m, const double gyr[3], const double acc[3])
{
    memcpy(m->live.gyr, gyr, sizeof m->live.gyr);
    memcpy(m->live.acc, acc, sizeof m->live.acc);
    m->use_live = 1;
}

void motion_free(motion_t *m)
{
    free(m->points);
    m->points = NULL;
    m->n = 0;
}
