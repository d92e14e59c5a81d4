/* flt_check FILE: load a compiled fault rule file with the hub's loader
 * (plant/faults.c) and print its report skeleton; exit 2 with one line on a
 * bad file. Lets the Python tests check that compiler and loader agree. */
#include <stdio.h>

#include "faults.h"

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: flt_check FILE\n");
        return 2;
    }
    flt_t *flt = NULL;
    char err[256];
    if (flt_load(&flt, argv[1], err, sizeof err) != 0) {
        fprintf(stderr, "flt_check: error: %s\n", err);
        return 2;
    }
    flt_report(flt, stdout);
    flt_free(flt);
    return 0;
}
