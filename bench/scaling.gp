# bench/scaling.gp — the plots of docs/PERFORMANCE.md from bench/scaling.sh's TSV files.
# Run in the folder holding them: gnuplot -e "title_suffix='llvmpipe ...'" bench/scaling.gp
if (!exists("title_suffix")) title_suffix = ""
set terminal pngcairo size 900,560 font "sans,11"
set datafile separator "\t"
set key top left
set grid
set ylabel "ms per frame (median)"

set output "triangles.png"
set title "Frame cost against triangles (256x256, antialias 2, six layers)\n" . title_suffix
set logscale xy
set xlabel "triangles"
# blocks: 0 real meshes (spider, bunny, 2CylinderEngine), 1 the sphere, 2 the knot at subdivision 0..2
plot "triangles.tsv" index 0 using 1:2 with points pt 7 ps 1.5 lc 1 title "six layers: real meshes", \
     "" index 1 using 1:2 with linespoints pt 7 lc 2 title "six layers: built-in sphere", \
     "" index 2 using 1:2 with linespoints pt 7 lc 3 title "six layers: built-in knot", \
     "" index 0 using 1:3 with points pt 5 ps 1.5 lc 1 title "floor: real meshes", \
     "" index 1 using 1:3 with linespoints pt 5 dt 2 lc 2 title "floor: sphere", \
     "" index 2 using 1:3 with linespoints pt 5 dt 2 lc 3 title "floor: knot", \
     "" index 0 using 1:2:6 with labels offset 0,1 font ",8" notitle

set output "pixels.png"
set title "Frame cost against pixels (the bunny, antialias 1)\n" . title_suffix
set xlabel "pixels (128² .. 4096²)"
plot "pixels.tsv" using 1:2 with linespoints pt 7 title "six layers", \
     "" using 1:3 with linespoints pt 5 title "floor (flat shader)", \
     "" using 1:4 with linespoints pt 9 title "PNG encode (daemon default: zlib 1, Up + RLE)"

unset logscale
set output "layers.png"
set title "Frame cost against layers (the bunny, 512x512, antialias 1)\n" . title_suffix
set xlabel "layers"
set yrange [0:*]
plot "layers.tsv" using 1:2 with linespoints pt 7 title "the style's layers, repeated", \
     "" using 1:3 with linespoints pt 5 title "floor (flat shader)"

set output "antialias.png"
set title "Frame cost against the antialias factor (the bunny, 256x256, six layers)\n" . title_suffix
set xlabel "antialias (samples per pixel = a²)"
set xtics 1
plot "antialias.tsv" using 1:2 with linespoints pt 7 title "six layers", \
     "" using 1:3 with linespoints pt 5 title "floor (flat shader)"
