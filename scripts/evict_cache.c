/* Drops files from the page cache (posix_fadvise POSIX_FADV_DONTNEED), so a
   benchmark can measure a cold start: `evict_cache FILE...`. Exit 1 when a file
   cannot be opened or the advice fails. */
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

int main(int argc, char **argv)
{
  int status = 0;
  for (int i = 1; i < argc; i++) {
    int fd = open(argv[i], O_RDONLY);
    /* Dirty pages are not dropped: write them back first. */
    int rc = fd < 0 ? -1 : fdatasync(fd) == 0 ? posix_fadvise(fd, 0, 0, POSIX_FADV_DONTNEED) : -1;
    if (rc != 0) {
      fprintf(stderr, "evict_cache: %s: cannot drop from the page cache\n", argv[i]);
      status = 1;
    }
    if (fd >= 0) close(fd);
  }
  return status;
}
