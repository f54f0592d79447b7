/* Not built: `make lint` runs the analyzers on this file first and expects them to complain, so a lint
 * run that silently checks nothing (wrong paths, a broken config) fails instead of passing. */
int planted_out_of_bounds(void)
{
    int a[4] = {0, 1, 2, 3};
    return a[4];
}
