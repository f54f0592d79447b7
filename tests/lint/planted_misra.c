/* Planted MISRA C:2012 violations: make lint checks that the MISRA addon reports them. */
int planted_misra(int a, int b);
int planted_misra(int a, int b)
{
    if (a > b) return a; /* 15.6 (no braces), 15.5 (second exit) */
    return a + b * 2; /* 12.1 (precedence) */
}
