/* posix port: the log line on stderr every file of the port writes (posix_port.h). In its own
 * file, below the others: with it in main.c the devices main.c wires up would call back into it. */
#include "posix_port.h"

#include <stdarg.h>
#include <stdio.h>

void lloc_posix_log(const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    const int n = vsnprintf(buf, sizeof(buf), fmt, ap);
    va_end(ap);
    if (n < 0) {
        return;
    }
    (void)fprintf(stderr, "lineloc-fw: %s\n", buf);
}
