// turbot-core-audit.elf: links every object of libturbot_core.a (and the
// generated codec) with --whole-archive and without --gc-sections, so the heap
// ban checks every function of the core, not only those an image reaches.
// Never run; main() exists because the start-up calls it.
int main() { return 0; }
