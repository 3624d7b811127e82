/* lodcast as a C library: prep a generated volume, render one frame, save a PNG.
   Build against an installed copy: cc embed.c $(pkg-config --cflags --libs --static lodcast)
   Run: ./a.out OUT.lcv OUT.png "$(pkg-config --variable=kerneldir lodcast)" */
#include <lodcast.h>
#include <stdio.h>

int main(int argc, char **argv)
{
  if (argc != 4) return fprintf(stderr, "usage: embed OUT.lcv OUT.png KERNEL_DIR\n"), 2;
  lc_Err err = {0};
  lc_PrepOptions prep = lc_prep_defaults();
  prep.progress = 0;
  lc_Source *src = lc_source_open("gen:marschner-lobb:48", NULL, &err);
  int rc = src ? lc_prep(src, argv[1], &prep, NULL, &err) : err.code;
  lc_source_close(src);
  lc_Brick *b = rc == LC_OK ? lc_brick_open(argv[1], &err) : NULL;
  lc_Renderer *r = b ? lc_renderer_new(&(lc_RendererConfig){.kernel_dir = argv[3]}, &err) : NULL;
  lc_TF tf;
  lc_RenderOptions opt = lc_render_defaults();
  opt.width = opt.height = 64;
  opt.tf = &tf;
  opt.camera = (lc_Camera){.eye = {24, -80, 24}, .target = {24, 24, 24}, .up = {0, 0, 1}, .fov = 40};
  lc_Image *img = NULL;
  if (r && (rc = lc_tf_preset(&tf, "ct-bone", &err)) == LC_OK) rc = lc_render(r, b, &opt, &img, NULL, &err);
  if (rc == LC_OK && !r) rc = err.code;
  if (rc == LC_OK) rc = lc_image_save_png(img, argv[2], &err);
  if (rc != LC_OK) fprintf(stderr, "embed: %s (%s)\n", err.msg, lc_strerror(rc));
  lc_image_free(img);
  lc_renderer_free(r);
  lc_brick_close(b);
  return rc == LC_OK ? 0 : 1;
}
