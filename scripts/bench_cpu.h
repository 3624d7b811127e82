/* The benchmark programs' report of the machine they ran on. */
#ifndef LC_BENCH_CPU_H
#define LC_BENCH_CPU_H

#include <stdio.h>
#include <string.h>

/* Prints "CPU: <model name>" from /proc/cpuinfo (nothing where it has none). */
static void print_cpu(void)
{
  FILE *f = fopen("/proc/cpuinfo", "r");
  char line[512];
  while (f && fgets(line, sizeof line, f))
    if (strncmp(line, "model name", 10) == 0) {
      char *v = strchr(line, ':');
      printf("CPU: %s", v ? v + 2 : line);
      break;
    }
  if (f) fclose(f);
}

#endif
