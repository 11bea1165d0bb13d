/* Preloaded into the sanitized nodelet manager (tools/sanitize.sh): dlclose keeps every library
 * loaded. The manager unloads the nodelets' libraries as it shuts down, and LeakSanitizer, which
 * reports at exit, then cannot name a single frame in them ("<unknown module>"). */
int dlclose(void *handle) {
  (void)handle;
  return 0;
}
